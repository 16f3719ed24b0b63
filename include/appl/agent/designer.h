// The embedded designer of Exp. 1 (docs/agent.md): a deterministic, offline designer that
// acts on a DesignSession only through its tools, exactly as a language-model designer
// would.  It reads the bundle and every row of D_N with read_demo_steps, analyses them
// (which object moves, which one the hand approaches first, whether the motion is regular
// in a mechanism's yaw frame, which initial positions co-vary across D_N without being
// coupled, how the actions relate to hand-object errors), proposes three priors of
// different families as A1-A3, reads the development feedback, records q3, derives A4
// from the best parent and the parent that covers its weakest cell group, and records q4.
//
// Everything it writes is a function of the tool results it received, so the same D_N
// and the same feedback give the same transcript (wall times aside).
#pragma once

#include <map>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/agent/session.h"

namespace appl::agent {

/// The families of priors the embedded designer can propose, in its fixed tie-break order.
inline constexpr const char* kDesignFamilies[] = {"task-frame", "object-relative", "residual-codec",
                                                  "phase-gating"};

/// What the designer found in D_N (every quantity is computed from tool results only).
struct DemoAnalysis {
  std::string task;
  std::vector<std::string> objects;  ///< world point fields of objects that are not always zero
  std::string moved;                 ///< the object field that moves most (mean |p(end) - p(0)|)
  std::string approached;            ///< the object the hand reaches first (within 1 cm of its closest)
  std::map<std::string, double> displacement;    ///< mean |p(end) - p(0)| per object, m
  std::map<std::string, double> min_hand_dist;   ///< mean over demos of min_t |hand - p|, m
  std::map<std::string, double> approach_time;   ///< mean normalized time of first approach
  std::string yaw_field;             ///< a yaw field of the schema ("" when none)
  std::string yaw_origin;            ///< the static object the yaw frame is anchored at
  double spread_world = 0;           ///< across-demo spread of the task vectors in world axes
  double spread_frame = 0;           ///< ... in the yaw frame
  bool frame_regular = false;        ///< spread_frame clearly below spread_world
  struct Pair {
    std::string a, b;
    double corr = 0;          ///< correlation across demos of the initial positions (strongest axis)
    double offset_spread = 0; ///< across-demo spread of b(0) - a(0), m (in the yaw frame if regular)
    bool coupled = false;     ///< the offset varies < max(1 mm, 0.1 x the positions' own spread):
                              ///< one mechanism or one rigid body
  };
  std::vector<Pair> pairs;                    ///< initial-position pairs that co-vary (|corr| >= 0.8)
  bool grasps = false;                        ///< some demonstration commands the fingers closed
  double contact_radius = 0.05;               ///< hand-object distance that marks engagement, m
  double engaged_fraction = 0;                ///< smallest per-demo fraction of rows engaged
  double gain_approach = 0, r2_approach = 0;  ///< move ≈ g (approached - hand) before engagement
  double gain_transport = 0, r2_transport = 0;///< move ≈ g (goal - moved) while engaged
  std::map<std::string, double> family_support;  ///< a score per family (higher = better supported)
  nlohmann::json ToJson() const;
};

/// One proposal: the slot, its family, the program and design as written, its outcome.
struct DesignerProposal {
  std::string candidate;
  std::string family;                ///< a kDesignFamilies entry; for A4 "<best>+<helper>"
  std::vector<std::string> parents;
  nlohmann::json prior, design;      ///< the final version written
  std::string status;                ///< "submitted" or "invalid"
  int versions = 0;
  int checks = 0;
};

struct DesignerMemory;  // what the designer read (the bundle and D_N), kept between its phases

struct DesignerRun {
  DemoAnalysis analysis;
  std::vector<DesignerProposal> proposals;  ///< A1, A2, A3, then A4 when Revise ran
  nlohmann::json q3 = nullptr, q4 = nullptr;
  int refusals = 0;                         ///< tool calls the session refused (0 in a normal run)
  std::vector<std::string> refused;         ///< "<tool>: <rule>" of each refusal
  std::shared_ptr<DesignerMemory> memory;   ///< set by ProposeInitial, used by Revise
};

class EmbeddedDesigner {
 public:
  /// Runs the whole session: ProposeInitial, then Revise.  Needs an evaluator in the
  /// session (get_dev_feedback); throws appl::Error when a step the protocol requires is
  /// refused in a way the designer cannot recover from (the transcript shows it).
  DesignerRun Run(DesignSession& session);

  /// Reads the bundle and D_N, analyses them, writes/checks/submits A1-A3.
  void ProposeInitial(DesignSession& session, DesignerRun& run);
  /// Reads the feedback, records q3, writes/checks/submits A4, reads A4's feedback, records q4.
  void Revise(DesignSession& session, DesignerRun& run);
};

}  // namespace appl::agent

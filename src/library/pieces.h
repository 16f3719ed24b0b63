// Internal to the embedded segmenter (segmenter.cc): grasp cycles and their pieces per
// demonstration, the template the demos agree on, the overlap rule and the skill texts.
#pragma once

#include <string>
#include <vector>

#include "appl/data/demos.h"
#include "appl/library/events.h"
#include "appl/library/segmentation.h"
#include "appl/library/segmenter.h"

namespace appl::library {

/// What a piece of a demonstration contains.
enum PieceFlag { kPieceGrasp = 1, kPieceRelease = 2, kPieceReorient = 4 };

/// One grasp cycle: the gripper command's closing interval [close, open) in which the
/// object's (debounced) grasp predicate holds over [grasp_on, grasp_off).
struct Cycle {
  int object = -1;
  int close = 0, open = 0;
  int grasp_on = 0, grasp_off = 0;  ///< grasp_off = steps when never released
};

/// A candidate skill in one demonstration, with the boundary at its end.
struct Piece {
  int object = -1;  ///< index into TaskSignals::objects, or -1
  int flags = 0;    ///< PieceFlag bits
  bool end_in_grasp = false;  ///< the boundary at its end lies inside a grasp
  int fixed_end = 0;          ///< end_in_grasp: the handoff step (a reorientation's onset or offset)
  int lo = 0, hi = 0;         ///< otherwise: the handoff lies in [lo + 1, hi] (release .. next close)
};

/// "transfer" (grasp and release), "pick" (grasp only), "reorient", "place" (release only),
/// "carry" (neither).
std::string PieceKindWord(int flags);

/// The grasp cycles of a demonstration, in order.
std::vector<Cycle> FindCycles(const TaskSignals& signals, const DemoEvents& events);

/// The reorientation phases [start, stop) of `object` inside [from, to).
std::vector<std::pair<int, int>> ReorientationPhases(const TaskSignals& signals, const DemoEvents& events, int object,
                                                     int from, int to, const SegmenterOptions& options);

/// The pieces of a demonstration: its grasp cycles split at reorientation phases.
std::vector<Piece> PiecesOf(const TaskSignals& signals, const DemoEvents& events, const SegmenterOptions& options);

/// Brings every demo's pieces to the most common sequence of (object, kind) signatures
/// (merging a regrasp of the same object where that makes a demo agree); returns that
/// sequence.  Throws appl::Error naming the demo that cannot be brought to it.
std::vector<std::string> AlignToTemplate(const TaskSignals& signals, std::vector<std::vector<Piece>>& pieces,
                                         const std::vector<data::DemoEpisode>& episodes);

/// Steps a range takes from a neighbour whose core has `neighbour_core` steps: the
/// overlap fraction of it, at least min_overlap_steps, always less than all of it.
int OverlapInto(int neighbour_core, const SegmenterOptions& options);

/// Fills skill k's description, handoff and handoff_event from the finished ranges.
void DescribeSkill(const TaskSignals& signals, const std::vector<data::DemoEpisode>& episodes,
                   const std::vector<DemoEvents>& events, const std::vector<std::vector<Piece>>& pieces,
                   Segmentation& segmentation, int k, const SegmenterOptions& options);

}  // namespace appl::library

// Description realization: what a compiled prior program depends on, which coordinates
// its actions live in, what it is invariant to (measured on the training data, not
// asserted by the author) and where its training support lies.  Rendered as PRIOR.md
// for people and agents, and as JSON.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/prior/program.h"
#include "appl/prior/support.h"

namespace appl::prior {

/// The response of the representation to one scene transformation.
struct Invariance {
  std::string name;         ///< e.g. "translate-scene", "rotate-scene", "move:handle"
  std::string description;  ///< e.g. "every world point moves by (+3, +3, 0) cm"
  std::vector<std::string> inputs_changed;  ///< inputs whose value changes
  std::vector<std::string> actions_changed; ///< action fields whose coordinates z change
  bool inputs_invariant() const { return inputs_changed.empty(); }
  bool actions_invariant() const { return actions_changed.empty(); }
  nlohmann::json ToJson() const;
};

/// Applies standard scene transformations to every training trajectory (observations
/// and actions transformed consistently by field kind) and compares the program's inputs
/// and action coordinates before and after:
///   translate-scene: every world point moves by (+3, +3, 0) cm;
///   rotate-scene:    points, vectors, orientations and headings rotate 15° about the
///                    vertical axis through the mean entry hand position;
///   move:<group>:    only one object's points move by (+3, +3, 0) cm (groups are the
///                    <name>_pos / prev_<name>_pos fields that vary in the data).
std::vector<Invariance> MeasureInvariances(const Program& program, const std::vector<Trajectory>& data);

/// Everything the description says, as data.
nlohmann::json DescribeJson(const Program& program, const Support& support,
                            const std::vector<Invariance>& invariances);
/// PRIOR.md.  `provenance` is one line on the training data (file, demonstrations).
std::string DescribeMarkdown(const Program& program, const Support& support,
                             const std::vector<Invariance>& invariances, const std::string& provenance);

/// One sentence per action field: its codec in words.
std::string DescribeCodec(const CodecSpec& codec);

}  // namespace appl::prior

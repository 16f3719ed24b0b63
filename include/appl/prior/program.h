// Structural prior programs: a declarative JSON description of what a policy's inputs
// are computed from, which coordinates its actions live in, what is gated, encoded,
// auxiliarily supervised and augmented.  Agents write programs; Program::Compile checks
// one against a task's observation and action schemas and turns it into evaluators that
// training and acting share.  The language is documented in docs/prior-language.md.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/core/error.h"
#include "appl/core/schema.h"

namespace appl::prior {

namespace detail {
struct Impl;
}

/// One problem found in a program, as data (for agents) and as a line (for people).
struct Diagnostic {
  std::string program;  ///< the program's id, or its file name when the id is unreadable
  std::string path;     ///< JSON pointer into the program, e.g. "/inputs/2/expr"
  std::string value;    ///< the offending value as text (may be empty)
  std::string rule;     ///< rule id: "syntax", "unknown-key", "missing-key", "type",
                        ///< "unknown-field", "unknown-name", "dimension-mismatch",
                        ///< "frame-mismatch", "non-causal", "not-invertible", "cycle",
                        ///< "range", "duplicate", "not-invariant", "encoding",
                        ///< "too-many-errors"; training adds "budget-exceeded"
                        ///< (docs/prior-language.md lists when each applies)
  std::string message;  ///< one sentence

  nlohmann::json ToJson() const;
  /// "<program>: <path>: <message> [rule <rule>; value <value>]"
  std::string ToString() const;
};

/// A program that does not compile.  what() joins the diagnostics' lines.
class ProgramError : public Error {
 public:
  explicit ProgramError(std::vector<Diagnostic> diagnostics);
  const std::vector<Diagnostic>& diagnostics() const { return diagnostics_; }
  nlohmann::json ToJson() const;

 private:
  std::vector<Diagnostic> diagnostics_;
};

/// What a program's call arguments are bound to for one call or one training episode
/// (Program::Bind): per argument slot, the task observation offset it reads (an object
/// argument follows the named object's fields at every row) or its constant value (a
/// number argument).  Default-constructed it binds nothing, and a program evaluated
/// without a binding uses its arguments' defaults.
class ArgBinding {
 public:
  ArgBinding() = default;
  /// Every argument's value, defaults filled in: {"object": "red", "height": 0.1}.
  const nlohmann::json& values() const { return values_; }
  int slots() const { return static_cast<int>(source_.size()); }
  /// Slot j: the task observation offset it reads, or -1 for a constant.
  int source(int j) const { return source_[j]; }
  double value(int j) const { return value_[j]; }

 private:
  friend class Program;
  nlohmann::json values_ = nlohmann::json::object();
  std::vector<int> source_;
  std::vector<double> value_;
};

/// Read-only view of the observations of one policy call: row 0 is the observation at
/// which the call started, row `length - 1` the newest.  Reads before row 0 or after the
/// last row repeat the edge row (the same rule as the environments' prev_ fields and the
/// training windows).  `shift`, when set, is added to every row (augmentation).  Rows are
/// the task's observations; `args` (not owned; null: the defaults) binds the program's
/// argument fields.
struct Timeline {
  const double* obs = nullptr;
  int length = 0;
  int dim = 0;
  const double* shift = nullptr;
  const ArgBinding* args = nullptr;
};

/// An observation trajectory with its actions (training data, in double precision) and
/// the arguments its episode was bound with.
struct Trajectory {
  int length = 0;
  std::vector<double> obs;      ///< length × obs_dim
  std::vector<double> actions;  ///< length × action_dim
  ArgBinding args;
  Timeline timeline(int obs_dim) const { return Timeline{obs.data(), length, obs_dim, nullptr, &args}; }
};

/// The lower-case words (runs of letters and digits) of a text, in order.
std::vector<std::string> InstructionWords(const std::string& text);

/// A call argument a program declares under "args" (docs/prior-language.md, "Call
/// arguments").  An object argument `a` whose values are scene objects v binds a field
/// a_<s> to v_<s> for every suffix s the values share (a_pos reads red_pos when the call
/// names red): it follows that object at every row.  A number argument `a` is a field `a`
/// of one value, constant over the call.  An instruction argument `a` is a field `a` that
/// encodes a text as a bag of words over the vocabulary of the instructions it was declared
/// with (counts, L2-normalized; words outside it are ignored), constant over the call.
enum class ArgType { kObject, kNumber, kInstruction };

struct ArgSpec {
  std::string name;
  ArgType type = ArgType::kObject;
  std::string about;                  ///< what the caller chooses, one sentence
  std::vector<std::string> one_of;    ///< object: the objects it may name
  std::vector<std::string> suffixes;  ///< object: the field suffixes it binds (schema order)
  std::string default_object;         ///< object, instruction: the value when a call leaves it out
  /// The segment role training binds (object: "grasped", instruction: "instruction");
  /// "" = the default.
  std::string train_from;
  std::vector<std::string> vocabulary;  ///< instruction: the words of one_of, sorted
  double min = 0, max = 0, default_number = 0;  ///< number: allowed range and default
  std::string unit;                             ///< number
  int offset = 0;  ///< first argument slot (slot j reads observation offset task_dim + j)
  int dim = 0;     ///< slots it fills
};

// The choices a program makes by name are parsed once, when it compiles, into these
// enums; the evaluator and the trainer switch on them.  Name() gives the program's
// spelling back (descriptions and JSON use it), and to_json writes that same string, so
// a spec field serializes as it was written.
enum class GateMode { kZero, kScale };
enum class EncoderType { kMlp, kRelation };
enum class Pool { kNone, kMax, kMean, kAttention };  ///< kNone: an mlp encoder
enum class AuxLoss { kMse, kL1, kBce };
enum class Codec { kNative, kFrame, kTarget, kResidual };
enum class CodecAt { kChunk, kStep };
enum class AugmentType { kTranslate };

/// "zero", "scale"; "mlp", "relation"; "" (kNone), "max", "mean", "attention"; "mse",
/// "l1", "bce"; "native", "frame", "target", "residual"; "chunk", "step"; "translate".
const char* Name(GateMode v);
const char* Name(EncoderType v);
const char* Name(Pool v);
const char* Name(AuxLoss v);
const char* Name(Codec v);
const char* Name(CodecAt v);
const char* Name(AugmentType v);
inline void to_json(nlohmann::json& j, GateMode v) { j = Name(v); }
inline void to_json(nlohmann::json& j, EncoderType v) { j = Name(v); }
inline void to_json(nlohmann::json& j, Pool v) { j = Name(v); }
inline void to_json(nlohmann::json& j, AuxLoss v) { j = Name(v); }
inline void to_json(nlohmann::json& j, Codec v) { j = Name(v); }
inline void to_json(nlohmann::json& j, CodecAt v) { j = Name(v); }
inline void to_json(nlohmann::json& j, AugmentType v) { j = Name(v); }

/// A named input: one block of the policy's input vector phi(o).
struct InputSpec {
  std::string name;
  std::string expr;                 ///< as written
  std::string canonical;            ///< parsed and re-printed (let names kept)
  std::string note;                 ///< optional author's note
  int dim = 0;
  int offset = 0;                   ///< first index in the input vector
  std::vector<std::string> fields;  ///< schema fields read (sorted)
  int lookback = 0;                 ///< deepest prev() nesting, in control steps
  bool latched = false;             ///< reads latch(...)
  std::vector<std::string> frames;  ///< frames used (sorted)
};

/// Attenuates inputs until a condition holds: multiplier g + (1 - g)·factor with
/// g = when (1/0 for a condition, or a smooth value in [0, 1]).
struct GateSpec {
  std::string name;
  std::string when;
  std::vector<std::string> apply_to;  ///< input names
  GateMode mode = GateMode::kZero;    ///< kZero: factor 0
  double factor = 0;
  bool smooth = false;                ///< `when` is a number, not a condition
};

/// A learned encoder over chosen inputs; its output joins the U-Net's global condition.
struct EncoderSpec {
  std::string name;
  EncoderType type = EncoderType::kMlp;
  std::vector<std::string> inputs;    ///< mlp: concatenated; relation: the set's members
  std::vector<int> input_offsets;     ///< offsets of those inputs in the input vector
  int in_dim = 0;                     ///< mlp: sum of dims; relation: each member's dim
  std::vector<int> hidden;
  int out = 0;
  Pool pool = Pool::kNone;            ///< relation only: max, mean or attention
  /// Number of learned parameters (weights and biases).
  int64_t Params() const;
};

/// An auxiliary prediction head on a learned encoder (training only).
struct AuxSpec {
  std::string name;
  std::string from;                   ///< encoder name
  int from_index = -1;
  std::string target;                 ///< expression; may read future(...)
  std::string mask;                   ///< optional condition; empty = always valid
  AuxLoss loss = AuxLoss::kMse;
  double weight = 0;
  std::vector<int> hidden;
  int dim = 0;
  int64_t Params(int from_dim) const;
};

/// How one action field is represented for the network (z) and back (a).
struct CodecSpec {
  std::string field;       ///< action schema field
  int offset = 0, dim = 0;
  FieldKind kind = FieldKind::kScalar;
  Codec codec = Codec::kNative;
  std::string frame;       ///< frame name ("world" when absent)
  std::string origin;      ///< target codec on a displacement: the point it displaces
  double scale = 1;        ///< target codec on a displacement: metres per action unit
  std::string base;        ///< residual codec: the linear term's expression
  double gain = 0;         ///< residual codec: k in z = T(a) + k·base
  bool fit_gain = false;   ///< gain "fit": least squares on the training data
  /// kChunk: the observation the chunk is predicted from; kStep: that of the step it
  /// executes at.
  CodecAt at = CodecAt::kChunk;
};

/// A label-preserving training-time transformation.
struct AugmentSpec {
  AugmentType type = AugmentType::kTranslate;
  std::vector<std::string> fields;  ///< point fields moved together (resolved)
  /// World-point action fields that move with them (a target the demonstrator reached
  /// moves with the scene); training translates these labels by the same offset.
  std::vector<std::string> action_fields;
  double range[3] = {0, 0, 0};      ///< offsets drawn uniformly from [-range, range]
};

class Program {
 public:
  /// Compiles `program` against the task's schemas.  `source` names the program in
  /// diagnostics when its id is missing (e.g. the file name).  Throws ProgramError.
  static Program Compile(const nlohmann::json& program, const ObservationSchema& obs,
                         const ObservationSchema& actions, const std::string& source = "");
  /// Reads and compiles a program file; JSON syntax errors become a "syntax" diagnostic
  /// with the byte offset.
  static Program Load(const std::filesystem::path& path, const ObservationSchema& obs,
                      const ObservationSchema& actions);

  Program(const Program&);
  Program& operator=(const Program&);
  Program(Program&&) noexcept;
  Program& operator=(Program&&) noexcept;
  ~Program();

  const std::string& id() const;
  const std::string& task() const;
  const std::string& summary() const;
  /// The program as written (plus fitted gains, see FitGains).
  const nlohmann::json& json() const;
  /// SHA-256 of the canonical JSON text (sorted keys, no whitespace).
  std::string Sha256() const;

  const ObservationSchema& obs_schema() const;
  const ObservationSchema& action_schema() const;
  const std::vector<InputSpec>& inputs() const;
  const std::vector<GateSpec>& gates() const;
  const std::vector<EncoderSpec>& encoders() const;
  const std::vector<AuxSpec>& aux() const;
  const std::vector<CodecSpec>& codecs() const;
  const std::vector<AugmentSpec>& augment() const;

  /// The declared call arguments (empty for most programs) and their fields, which
  /// expressions read like observation fields.
  const std::vector<ArgSpec>& args() const;
  const std::vector<FieldSpec>& arg_fields() const;
  /// Checks `args` (a JSON object) against the declarations and binds it; arguments left
  /// out take their defaults.  Throws appl::Error naming the argument, the value and the
  /// rule (unknown argument, not one of the objects, outside the range, wrong type).
  ArgBinding Bind(const nlohmann::json& args) const;
  /// The values training binds for an episode whose segment recorded `roles` (e.g.
  /// {"grasped": "red"}): an object argument with train_from takes that role's object;
  /// every other argument its default.  Throws appl::Error when the role names an object
  /// the argument does not allow.
  nlohmann::json TrainingArgs(const nlohmann::json& roles) const;
  /// JSON Schema (draft 7) of a call's argument object: one property per argument
  /// (objects as an enum, numbers with their range), none required, nothing else allowed.
  nlohmann::json ArgsSchema() const;

  int input_dim() const;
  int action_dim() const;
  /// Inputs that no encoder consumes: they enter the global condition directly.
  std::vector<int> passthrough_inputs() const;
  /// Width of the global condition: passthrough input dims plus encoder outputs.
  int cond_dim() const;
  /// Deepest prev() lookback over inputs, gates and codecs.
  int lookback() const;
  /// Schema fields read by inputs, gates or codecs (sorted); the others are ignored.
  std::vector<std::string> fields_read() const;
  /// Whether any codec decodes with the observation of the step it executes at.
  bool decodes_per_step() const;
  /// Whether fitted gains are still to be computed (FitGains has not run).
  bool needs_fit() const;

  /// Input vector phi at row t (length input_dim) and the gate multiplier of every input
  /// component (1 when ungated).
  void Inputs(const Timeline& tl, int t, double* phi, double* gate) const;
  /// Action encoding z = E(a) and decoding a = D(z) for the action executed at row
  /// `step_t` of a chunk predicted at row `chunk_t`.
  void Encode(const Timeline& tl, int chunk_t, int step_t, const double* a, double* z) const;
  void Decode(const Timeline& tl, int chunk_t, int step_t, const double* z, double* a) const;
  /// Target of auxiliary head `head` at row t; false when masked (future beyond the
  /// trajectory's end, or the mask condition is false).
  bool AuxTarget(const Timeline& tl, int t, int head, double* target) const;

  /// Fits every "fit" gain by least squares over all steps of `data` (z ≈ 0 on the
  /// demonstrations: k = -Σ T(a)·b / Σ b·b) and records it in json() under
  /// /action/<field>/fitted_gain.  Throws Error when a base term is zero everywhere.
  void FitGains(const std::vector<Trajectory>& data);

 private:
  Program();
  std::unique_ptr<detail::Impl> impl_;
};

/// The plain state-history program (baseline B0): inputs prev(obs, k) for k = To-1 .. 1,
/// then obs; native actions.  `task` is the schema name.
nlohmann::json StateHistoryProgram(const std::string& task, int n_obs_steps);

/// Names of the standard translation group: every point field in the world frame.
std::vector<std::string> WorldPointFields(const ObservationSchema& obs);

}  // namespace appl::prior

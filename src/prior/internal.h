// Compiled form of a prior program, shared by the compiler (compile.cc) and the
// evaluator (eval.cc).  Not installed: nothing outside src/prior sees these types.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "appl/prior/program.h"

namespace appl::prior::detail {

/// Value types.  Numbers carry a geometric tag so frame methods can refuse a world
/// vector where a world point is expected (and the reverse).
enum class Base { kNum, kBool, kQuat, kYaw };
enum class Geo { kPlain, kPoint, kVector };  ///< kPoint/kVector: world-frame geometry

struct Type {
  Base base = Base::kNum;
  int dim = 1;
  Geo geo = Geo::kPlain;
};

enum class Op {
  kConst, kField, kObs, kConcat, kComponent,
  kNeg, kNot, kAdd, kSub, kMul, kDiv, kLt, kLe, kGt, kGe, kEq, kNe, kAnd, kOr,
  kDot, kCross, kNorm, kDist, kAbs, kSqrt, kSin, kCos, kTanh, kAtan2, kMin, kMax, kClip,
  kPxy, kRotate, kConj, kYawOfQuat, kAngle, kStep, kSmooth, kSelect,
  kPrev, kLatchChunk, kLatchCall, kFuture, kCallSteps,
  kFramePoint, kFrameVec, kFrameWorldPoint, kFrameWorldVec,
};

struct Node {
  Op op = Op::kConst;
  Type type;
  int slot = 0;           ///< output offset in the scratch buffer
  std::vector<int> kids;  ///< child node ids
  int offset = 0;         ///< kField: observation offset; kComponent: index
  int k = 0;              ///< kPrev/kFuture: steps; frame methods: frame id
  double value = 0;       ///< kConst value; kSmooth width
  bool future = false;    ///< the subtree reads future(...)
  double cost = 1;        ///< nodes visited by one evaluation (frames included)
  int height = 1;         ///< evaluation recursion depth (frames included)
};

/// A coordinate frame: world-from-frame rotation R and origin o, evaluated at a row.
struct FrameDef {
  std::string name;
  enum class Kind { kWorld, kPose, kYaw, kPoint, kSwitch } kind = Kind::kWorld;
  int origin = -1;       ///< node id of the origin point (or -1: world origin)
  int orient = -1;       ///< node id of the quat / yaw / angle (or -1: world axes)
  int when = -1;         ///< kSwitch: condition node
  int then_frame = -1, else_frame = -1;
  double cost = 0;       ///< nodes visited by one evaluation of the frame
  int height = 0;        ///< evaluation recursion depth of the frame
};

/// Compiled codec (the parts of CodecSpec the evaluator needs).
struct CodecDef {
  /// The map T from the action field to z (without a residual's linear term), from the
  /// codec, the field's kind and its dimension.  kIdentity: native, or a field that is
  /// not 3-D; kPoint: z = R^T (a - o); kVector: z = R^T a; kDisplacedTarget (target
  /// codec on a displacement): z = R^T (origin + scale·a - o).
  enum class Map { kIdentity, kPoint, kVector, kDisplacedTarget } map = Map::kIdentity;
  int frame = 0;   ///< frame id (0 = world)
  int origin = -1; ///< node id (target codec on a displacement)
  int base = -1;   ///< node id (residual)
};

/// Where argument field f lives: its first slot (it reads row offsets obs.dim() + slot
/// ...), and for an object argument the task offset of the field it stands for on each
/// object of one_of, in that order (empty for numbers and instructions).
struct ArgFieldDef {
  int slot = 0;
  std::vector<int> sources;
};

struct Impl {
  nlohmann::json json;
  std::string id, task, summary;
  ObservationSchema obs, act;

  std::vector<Node> nodes;
  int scratch = 0;  ///< doubles of scratch space one evaluation needs
  std::vector<FrameDef> frames;  ///< frames[0] is "world"

  std::vector<InputSpec> inputs;
  std::vector<int> input_roots;
  std::vector<GateSpec> gates;
  std::vector<int> gate_roots;
  std::vector<int> gate_of_component;  ///< per input-vector component: gate index or -1
  std::vector<EncoderSpec> encoders;
  std::vector<AuxSpec> aux;
  std::vector<int> aux_target_roots, aux_mask_roots;  ///< mask -1 when absent
  std::vector<CodecSpec> codecs;
  std::vector<CodecDef> codec_defs;
  std::vector<AugmentSpec> augment;
  int input_dim = 0;
  int lookback = 0;
  std::vector<std::string> fields_read;
  /// Call arguments: their specs, their fields with where each lives and may read (see
  /// ArgFieldDef) and the binding of their defaults, used when a timeline carries none.
  std::vector<ArgSpec> args;
  std::vector<FieldSpec> arg_fields;
  std::vector<ArgFieldDef> arg_field_defs;  ///< one per arg_fields entry
  int arg_slots = 0;
  ArgBinding default_args;
};

/// Reads the program's spelling of a choice (names.cc); false when `text` is none of
/// them.  Defined for the enums of program.h.
template <typename E>
bool Parse(const std::string& text, E* out);
/// The spellings Parse accepts, in order, joined by ", " (for diagnostics).
template <typename E>
std::string Choices();

/// Evaluation state for one call: the timeline, the chunk row and scratch space.
struct Ctx {
  const Impl* p = nullptr;
  const Timeline* tl = nullptr;
  const ArgBinding* args = nullptr;  ///< the timeline's binding, or the defaults
  int chunk_t = 0;
  bool future_beyond_end = false;
  double* s = nullptr;  ///< scratch (Impl::scratch doubles)
};

/// Evaluates node `id` at row t into ctx.s[node.slot ...].
void Eval(Ctx& ctx, int id, int t);
/// World-from-frame rotation and origin of frame `f` at row t.
void EvalFrame(Ctx& ctx, int f, int t, Eigen::Matrix3d& R, Eigen::Vector3d& o);

}  // namespace appl::prior::detail

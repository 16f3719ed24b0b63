// The spellings of the choices a program makes by name, one table per enum: Name() reads
// them one way, Parse() and Choices() (the compiler's) the other.
#include <utility>

#include "appl/core/error.h"
#include "internal.h"

namespace appl::prior {
namespace detail {

template <typename E>
struct Spellings;

#define APPL_PRIOR_SPELLINGS(E, ...)                                        \
  template <>                                                              \
  struct Spellings<E> {                                                    \
    static constexpr std::pair<E, const char*> kTable[] = {__VA_ARGS__}; \
  };

APPL_PRIOR_SPELLINGS(GateMode, {GateMode::kZero, "zero"}, {GateMode::kScale, "scale"})
APPL_PRIOR_SPELLINGS(EncoderType, {EncoderType::kMlp, "mlp"}, {EncoderType::kRelation, "relation"})
APPL_PRIOR_SPELLINGS(Pool, {Pool::kMax, "max"}, {Pool::kMean, "mean"}, {Pool::kAttention, "attention"})
APPL_PRIOR_SPELLINGS(AuxLoss, {AuxLoss::kMse, "mse"}, {AuxLoss::kL1, "l1"}, {AuxLoss::kBce, "bce"})
APPL_PRIOR_SPELLINGS(Codec, {Codec::kNative, "native"}, {Codec::kFrame, "frame"}, {Codec::kTarget, "target"},
                     {Codec::kResidual, "residual"})
APPL_PRIOR_SPELLINGS(CodecAt, {CodecAt::kChunk, "chunk"}, {CodecAt::kStep, "step"})
APPL_PRIOR_SPELLINGS(AugmentType, {AugmentType::kTranslate, "translate"})
#undef APPL_PRIOR_SPELLINGS

template <typename E>
bool Parse(const std::string& text, E* out) {
  for (const auto& [value, name] : Spellings<E>::kTable) {
    if (text == name) {
      *out = value;
      return true;
    }
  }
  return false;
}

template <typename E>
std::string Choices() {
  std::string out;
  for (const auto& [value, name] : Spellings<E>::kTable) out += (out.empty() ? "" : ", ") + std::string(name);
  return out;
}

template <typename E>
const char* NameOf(E v) {
  for (const auto& [value, name] : Spellings<E>::kTable)
    if (value == v) return name;
  APPL_DEMAND(false, "prior: enum value ", static_cast<int>(v), " has no spelling");
}

#define APPL_PRIOR_INSTANTIATE(E)                           \
  template bool Parse<E>(const std::string& text, E* out); \
  template std::string Choices<E>();
APPL_PRIOR_INSTANTIATE(GateMode)
APPL_PRIOR_INSTANTIATE(EncoderType)
APPL_PRIOR_INSTANTIATE(Pool)
APPL_PRIOR_INSTANTIATE(AuxLoss)
APPL_PRIOR_INSTANTIATE(Codec)
APPL_PRIOR_INSTANTIATE(CodecAt)
APPL_PRIOR_INSTANTIATE(AugmentType)
#undef APPL_PRIOR_INSTANTIATE

}  // namespace detail

const char* Name(GateMode v) { return detail::NameOf(v); }
const char* Name(EncoderType v) { return detail::NameOf(v); }
const char* Name(Pool v) { return v == Pool::kNone ? "" : detail::NameOf(v); }
const char* Name(AuxLoss v) { return detail::NameOf(v); }
const char* Name(Codec v) { return detail::NameOf(v); }
const char* Name(CodecAt v) { return detail::NameOf(v); }
const char* Name(AugmentType v) { return detail::NameOf(v); }

}  // namespace appl::prior

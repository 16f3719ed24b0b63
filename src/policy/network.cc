#include "appl/policy/network.h"

#include <cmath>

#include "appl/core/error.h"

namespace appl::policy {

MlpImpl::MlpImpl(int in, const std::vector<int>& hidden, int out) {
  int prev = in;
  std::vector<int> widths = hidden;
  widths.push_back(out);
  for (size_t i = 0; i < widths.size(); ++i) {
    layers_.push_back(register_module("linear" + std::to_string(i), torch::nn::Linear(prev, widths[i])));
    prev = widths[i];
  }
}

torch::Tensor MlpImpl::forward(torch::Tensor x) {
  for (size_t i = 0; i < layers_.size(); ++i) {
    x = layers_[i]->forward(x);
    if (i + 1 < layers_.size()) x = Mish(x);
  }
  return x;
}

EncoderImpl::EncoderImpl(const prior::EncoderSpec& spec, const std::vector<int64_t>& columns) : spec_(spec) {
  if (spec.type == prior::EncoderType::kMlp) {
    APPL_DEMAND(static_cast<int>(columns.size()) == spec.in_dim, "mlp encoder '", spec.name, "' columns");
    columns_ = register_buffer("columns", torch::tensor(columns, torch::kInt64));
    mlp_ = register_module("mlp", Mlp(spec.in_dim, spec.hidden, spec.out));
  } else {
    const int64_t m = static_cast<int64_t>(spec.inputs.size());
    APPL_DEMAND(static_cast<int64_t>(columns.size()) == m * spec.in_dim, "relation encoder '", spec.name, "' columns");
    columns_ = register_buffer("columns", torch::tensor(columns, torch::kInt64).reshape({m, spec.in_dim}));
    mlp_ = register_module("member_mlp", Mlp(spec.in_dim, spec.hidden, spec.out));
    if (spec.pool == prior::Pool::kAttention) {
      key_ = register_module("key", torch::nn::Linear(spec.out, spec.out));
      value_ = register_module("value", torch::nn::Linear(spec.out, spec.out));
      query_ = register_parameter("query", torch::randn({spec.out}) / std::sqrt(static_cast<double>(spec.out)));
    }
  }
}

torch::Tensor EncoderImpl::forward(const torch::Tensor& phi) {
  if (spec_.type == prior::EncoderType::kMlp) return mlp_->forward(phi.index_select(1, columns_));
  // (B, M, k): one row per set member, the same MLP for every member.
  const int64_t m = columns_.size(0), k = columns_.size(1);
  auto members = phi.index_select(1, columns_.reshape({-1})).reshape({phi.size(0), m, k});
  auto e = mlp_->forward(members);  // (B, M, out)
  if (spec_.pool == prior::Pool::kMax) return std::get<0>(e.max(1));
  if (spec_.pool == prior::Pool::kMean) return e.mean(1);
  auto scores = torch::matmul(key_->forward(e), query_) / std::sqrt(static_cast<double>(spec_.out));  // (B, M)
  auto w = torch::softmax(scores, 1).unsqueeze(2);
  return (w * value_->forward(e)).sum(1);
}

namespace {
// The columns of phi an encoder reads: every column of its inputs, in listed order (for a
// relation encoder, member after member).
std::vector<int64_t> EncoderColumns(const prior::Program& p, const prior::EncoderSpec& spec) {
  std::vector<int64_t> cols;
  for (const auto& name : spec.inputs)
    for (const auto& in : p.inputs())
      if (in.name == name)
        for (int c = 0; c < in.dim; ++c) cols.push_back(in.offset + c);
  return cols;
}
}  // namespace

PriorNetworkImpl::PriorNetworkImpl(const prior::Program& program, int action_dim, const NetworkConfig& net)
    : aux_specs_(program.aux()) {
  APPL_CHECK(action_dim == program.action_dim(), "network: ", action_dim, " action channels but prior '",
             program.id(), "' encodes ", program.action_dim());
  std::vector<int64_t> pass;
  for (int i : program.passthrough_inputs())
    for (int c = 0; c < program.inputs()[i].dim; ++c) pass.push_back(program.inputs()[i].offset + c);
  passthrough_ = register_buffer("passthrough", torch::tensor(pass, torch::kInt64));
  for (const auto& spec : program.encoders()) {
    encoders_.push_back(register_module("encoder_" + spec.name, Encoder(spec, EncoderColumns(program, spec))));
    encoder_names_.push_back(spec.name);
  }
  for (const auto& h : program.aux()) {
    const int from = program.encoders()[h.from_index].out;
    heads_.push_back(register_module("aux_" + h.name, Mlp(from, h.hidden, h.dim)));
  }
  cond_dim_ = program.cond_dim();
  APPL_CHECK(cond_dim_ >= 1, "prior '", program.id(), "': the global condition is empty");
  unet_ = register_module("unet", ConditionalUnet1D(action_dim, cond_dim_, net));
}

Encoded PriorNetworkImpl::Encode(const torch::Tensor& phi) {
  Encoded out;
  std::vector<torch::Tensor> parts;
  if (passthrough_.numel() > 0) parts.push_back(phi.index_select(1, passthrough_));
  for (auto& e : encoders_) {
    out.features.push_back(e->forward(phi));
    parts.push_back(out.features.back());
  }
  out.cond = parts.size() == 1 ? parts[0] : torch::cat(parts, 1);
  return out;
}

torch::Tensor PriorNetworkImpl::AuxiliaryLoss(const Encoded& enc, const torch::Tensor& targets, const torch::Tensor& mask) {
  if (heads_.empty()) return {};
  torch::Tensor total;
  int64_t col = 0;
  for (size_t h = 0; h < heads_.size(); ++h) {
    const auto& spec = aux_specs_[h];
    auto pred = heads_[h]->forward(enc.features[spec.from_index]);
    auto y = targets.narrow(1, col, spec.dim);
    col += spec.dim;
    torch::Tensor per_row;
    if (spec.loss == prior::AuxLoss::kMse) per_row = (pred - y).pow(2).mean(1);
    else if (spec.loss == prior::AuxLoss::kL1) per_row = (pred - y).abs().mean(1);
    else per_row = torch::binary_cross_entropy_with_logits(pred, y, {}, {}, at::Reduction::None).mean(1);
    auto m = mask.select(1, static_cast<int64_t>(h));
    auto loss = (per_row * m).sum() / m.sum().clamp_min(1.0) * spec.weight;
    total = total.defined() ? total + loss : loss;
  }
  return total;
}

int64_t PriorNetworkImpl::PriorParameterCount() const {
  int64_t n = 0;
  for (const auto& e : encoders_)
    for (const auto& p : e->parameters()) n += p.numel();
  for (const auto& h : heads_)
    for (const auto& p : h->parameters()) n += p.numel();
  return n;
}

std::vector<std::pair<std::string, std::vector<torch::Tensor>>> PriorNetworkImpl::LearnedModules() {
  std::vector<std::pair<std::string, std::vector<torch::Tensor>>> out;
  out.emplace_back("unet", unet_->parameters());
  for (size_t i = 0; i < encoders_.size(); ++i) out.emplace_back("encoder:" + encoder_names_[i], encoders_[i]->parameters());
  for (size_t h = 0; h < heads_.size(); ++h) out.emplace_back("aux:" + aux_specs_[h].name, heads_[h]->parameters());
  return out;
}

int64_t NetworkParameterCount(const prior::Program& program, int action_dim, const NetworkConfig& net) {
  ConditionalUnet1D unet(action_dim, program.cond_dim(), net);
  int64_t n = unet->ParameterCount();
  for (const auto& e : program.encoders()) n += e.Params();
  for (const auto& h : program.aux()) n += h.Params(program.encoders()[h.from_index].out);
  return n;
}

}  // namespace appl::policy

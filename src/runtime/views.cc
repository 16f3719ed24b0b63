#include "appl/runtime/views.h"

#include <algorithm>

#include "appl/core/error.h"
#include "appl/core/rng.h"
#include "appl/core/strings.h"
#include "appl/library/skill_data.h"

namespace appl::runtime {

namespace {

struct Spelling {
  InterfaceView view;
  const char* name;
};
constexpr Spelling kViews[] = {{InterfaceView::kFull, "full"},
                               {InterfaceView::kNoInterface, "no-interface"},
                               {InterfaceView::kNoPrior, "no-prior"},
                               {InterfaceView::kNoVerification, "no-verification"}};

// A callable under another name that runs `target`.
class Alias : public exec::CallablePolicy {
 public:
  Alias(std::string name, const exec::CallablePolicy& target) : name_(std::move(name)), target_(target) {}
  const std::string& name() const override { return name_; }
  const nlohmann::json& args_schema() const override { return target_.args_schema(); }
  std::unique_ptr<tasks::Controller> Bind(const nlohmann::json& args, const tasks::Env& env) const override {
    return target_.Bind(args, env);
  }
  nlohmann::json Applicability(const tasks::Env& env, const nlohmann::json& args) const override {
    return target_.Applicability(env, args);
  }

 private:
  std::string name_;
  const exec::CallablePolicy& target_;
};

// A callable that runs `target` with fixed arguments and takes none itself.
class Bound : public exec::CallablePolicy {
 public:
  Bound(std::string name, const exec::CallablePolicy& target, nlohmann::json args)
      : name_(std::move(name)), target_(target), args_(std::move(args)) {}
  const std::string& name() const override { return name_; }
  const nlohmann::json& args_schema() const override { return schema_; }
  std::unique_ptr<tasks::Controller> Bind(const nlohmann::json&, const tasks::Env& env) const override {
    return target_.Bind(args_, env);
  }
  nlohmann::json Applicability(const tasks::Env& env, const nlohmann::json&) const override {
    return target_.Applicability(env, args_);  // checked with the instruction this entry gives
  }

 private:
  std::string name_;
  const exec::CallablePolicy& target_;
  nlohmann::json args_;
  nlohmann::json schema_ = {{"type", "object"}, {"properties", nlohmann::json::object()}, {"additionalProperties", false}};
};

// The plain state-history baseline: a library names it "<skill>.B0".
bool IsBaseline(const CataloguePolicy& p) {
  const std::string suffix = ".B0";
  return p.name.size() > suffix.size() && p.name.compare(p.name.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// Keeps a skill's name and order only.
void StripCues(CatalogueSkill& s, bool keep_criterion) {
  s.description.clear();
  s.handoff.clear();
  s.entry.clear();
  s.exit.clear();
  s.exit_varies.clear();
  s.min_steps = s.max_steps = 0;
  if (!keep_criterion) s.criterion.clear();
}

// Relabels a skill's policies "<skill>.A", ".B", ... in an order drawn from `seed`,
// keeping only their argument schema (and, when asked, their verification counts).
// `targets` (the library names, in the skill's policy order) is permuted alike.
void Relabel(CatalogueSkill& s, std::vector<std::string>& targets, uint64_t seed, bool keep_verification) {
  std::vector<CataloguePolicy>& ps = s.policies;
  APPL_CHECK(ps.size() <= 26, "skill '", s.name, "' has ", ps.size(), " policies: a view labels at most 26 (A-Z)");
  Rng rng(DeriveSeed("interface-view", seed, static_cast<uint64_t>(s.order)));
  for (size_t i = ps.size(); i > 1; --i) {  // Fisher-Yates
    const size_t j = static_cast<size_t>(rng.UniformInt(i));
    std::swap(ps[i - 1], ps[j]);
    std::swap(targets[i - 1], targets[j]);
  }
  for (size_t i = 0; i < ps.size(); ++i) {
    CataloguePolicy q;
    q.name = s.name + "." + std::string(1, static_cast<char>('A' + i));
    q.args_schema = ps[i].args_schema;
    if (keep_verification) {
      q.passed = ps[i].passed;
      q.runs = ps[i].runs;
      q.transient = ps[i].transient;
    }
    ps[i] = std::move(q);
  }
}

}  // namespace

const char* ViewName(InterfaceView view) {
  for (const auto& s : kViews)
    if (s.view == view) return s.name;
  return "?";
}

InterfaceView ParseView(const std::string& name) {
  std::vector<std::string> known;
  for (const auto& s : kViews) {
    if (name == s.name) return s.view;
    known.emplace_back(s.name);
  }
  throw Error("interface view '" + name + "': unknown (known: " + Join(known, ", ") + ")");
}

std::vector<InterfaceView> AllViews() {
  std::vector<InterfaceView> out;
  for (const auto& s : kViews) out.push_back(s.view);
  return out;
}

LibraryView MakeView(const Catalogue& full, const exec::PolicySet& policies, InterfaceView view, uint64_t seed) {
  LibraryView out;
  out.view = view;
  out.catalogue = full;
  for (CatalogueSkill& s : out.catalogue.skills) {
    std::vector<std::string> targets;  // the library policy each of s.policies stands for
    for (const CataloguePolicy& p : s.policies) targets.push_back(p.name);
    switch (view) {
      case InterfaceView::kFull:
        break;
      case InterfaceView::kNoInterface:
        StripCues(s, false);
        Relabel(s, targets, seed, false);
        break;
      case InterfaceView::kNoPrior:
        StripCues(s, true);
        Relabel(s, targets, seed, true);
        break;
      case InterfaceView::kNoVerification: {
        if (s.policies.size() > 3)
          for (size_t i = 0; i < s.policies.size(); ++i)
            if (IsBaseline(s.policies[i])) {
              s.policies.erase(s.policies.begin() + static_cast<std::ptrdiff_t>(i));
              targets.erase(targets.begin() + static_cast<std::ptrdiff_t>(i));
              break;
            }
        if (s.policies.size() > 3) {
          s.policies.resize(3);
          targets.resize(3);
        }
        for (CataloguePolicy& p : s.policies) {
          p.passed = p.runs = p.transient = 0;
          p.usage.clear();
        }
        break;
      }
    }
    for (size_t i = 0; i < s.policies.size(); ++i) {
      const exec::CallablePolicy* real = policies.Find(targets[i]);
      APPL_CHECK(real != nullptr, "interface view: the catalogue's policy '", targets[i], "' is not among the callables");
      out.policies.Add(std::make_unique<Alias>(s.policies[i].name, *real));
      out.stands_for[s.policies[i].name] = targets[i];
    }
  }
  return out;
}

LibraryView MakeStandInView(const Catalogue& full, const exec::CallablePolicy& standin, const std::string& description,
                            const nlohmann::json& support) {
  LibraryView out;
  out.view = InterfaceView::kFull;
  out.catalogue = full;
  for (CatalogueSkill& s : out.catalogue.skills) {
    const std::string instruction = library::InstructionOfSkill(s.name);
    CataloguePolicy p;
    p.name = s.name + ".standin";
    p.prior = "standin";
    p.description = description;
    p.support = support;
    p.usage = "The multi-task stand-in asked to \"" + instruction + "\". It was not verified.";
    s.policies = {p};
    out.policies.Add(std::make_unique<Bound>(p.name, standin, nlohmann::json{{"instruction", instruction}}));
    out.stands_for[p.name] = standin.name();
  }
  return out;
}

}  // namespace appl::runtime

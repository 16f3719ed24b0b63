#include "appl/exec/policy.h"

#include "appl/agent/tools.h"
#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/policy/controller.h"

namespace appl::exec {
using json = nlohmann::json;

void PolicySet::Add(std::unique_ptr<CallablePolicy> policy) {
  APPL_CHECK(policy != nullptr, "policy set: a null policy");
  const std::string name = policy->name();
  APPL_CHECK(!name.empty(), "policy set: a policy without a name");
  APPL_CHECK(!policies_.count(name), "policy set: policy name '", name, "' is used twice (names are unique)");
  // A schema valijson cannot read would fail every call; refuse it here instead.
  try {
    (void)agent::ValidateAgainstSchema(policy->args_schema(), json::object());
  } catch (const std::exception& e) {
    throw Error("policy set: the argument schema of '" + name + "' is not a JSON Schema valijson can read (" +
                e.what() + ")");
  }
  policies_.emplace(name, std::move(policy));
}

const CallablePolicy* PolicySet::Find(const std::string& name) const {
  auto it = policies_.find(name);
  return it == policies_.end() ? nullptr : it->second.get();
}

std::vector<std::string> PolicySet::Names() const {
  std::vector<std::string> out;
  for (const auto& [name, p] : policies_) out.push_back(name);
  return out;
}

namespace {

class PlannerPolicy final : public CallablePolicy {
 public:
  PlannerPolicy(const tasks::Task& task, std::string name) : task_(task), name_(std::move(name)) {
    json predicates = json::array();
    for (const auto& p : task.spec().predicates) predicates.push_back(p.name);
    schema_ = {{"type", "object"},
               {"properties",
                {{"goal",
                  {{"type", "array"},
                   {"items", {{"type", "string"}, {"enum", predicates}}},
                   {"minItems", 1},
                   {"uniqueItems", true}}}}},
               {"required", {"goal"}},
               {"additionalProperties", false}};
  }
  const std::string& name() const override { return name_; }
  const json& args_schema() const override { return schema_; }
  std::unique_ptr<tasks::Controller> Bind(const json& args, const tasks::Env&) const override {
    return task_.MakeScripted(args.at("goal").get<std::vector<std::string>>());
  }

 private:
  const tasks::Task& task_;
  std::string name_;
  json schema_;
};

class PackagePolicy final : public CallablePolicy {
 public:
  PackagePolicy(policy::Policy policy, json schema, std::string name, uint64_t seed)
      : policy_(std::move(policy)), schema_(std::move(schema)), name_(std::move(name)), seed_(seed) {}
  const std::string& name() const override { return name_; }
  const json& args_schema() const override { return schema_; }
  std::unique_ptr<tasks::Controller> Bind(const json& args, const tasks::Env& env) const override {
    policy::CheckCompatible(policy_, env.spec());
    return std::make_unique<policy::PolicyController>(policy_, seed_, policy_.program().Bind(args));
  }
  json Applicability(const tasks::Env& env, const json& args) const override {
    policy::CheckCompatible(policy_, env.spec());
    const std::vector<double>& o = env.observation();
    const prior::ArgBinding binding = policy_.program().Bind(args);
    const prior::Timeline tl{o.data(), 1, static_cast<int>(o.size()), nullptr, &binding};
    return policy_.support().CheckAt(policy_.program(), tl, 0, /*entry=*/false).ToJson();
  }

 private:
  policy::Policy policy_;
  json schema_;
  std::string name_;
  uint64_t seed_;
};

}  // namespace

std::unique_ptr<CallablePolicy> LoadPackagePolicy(const std::filesystem::path& dir, const std::string& name,
                                                  uint64_t seed) {
  policy::Policy p = policy::Policy::Load(dir);
  const std::filesystem::path schema_path = dir / "args.schema.json";
  json schema;
  try {
    schema = json::parse(ReadFile(schema_path));
  } catch (const json::exception& e) {
    throw Error("policy package " + dir.string() + ": args.schema.json is not JSON (" + e.what() + ")");
  }
  APPL_CHECK(schema.is_object(), "policy package ", dir.string(), ": args.schema.json must hold a JSON object");
  return std::make_unique<PackagePolicy>(std::move(p), std::move(schema), name, seed);
}

std::unique_ptr<CallablePolicy> MakePlannerPolicy(const tasks::Task& task, const std::string& name) {
  return std::make_unique<PlannerPolicy>(task, name);
}

}  // namespace appl::exec

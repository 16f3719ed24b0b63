// Test helper: a callable policy that holds the TCP where it is with the gripper open —
// a policy that never achieves anything (the verifier's and the composer's bad policy).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/exec/policy.h"

namespace appl::testing {

class HoldStill final : public exec::CallablePolicy {
 public:
  explicit HoldStill(std::string name = "hold_still") : name_(std::move(name)) {}
  const std::string& name() const override { return name_; }
  const nlohmann::json& args_schema() const override { return schema_; }
  std::unique_ptr<tasks::Controller> Bind(const nlohmann::json&, const tasks::Env&) const override {
    struct C final : tasks::Controller {
      std::vector<double> pose;
      void Reset(const tasks::Env& env) override {
        pose = env.last_realized();
        if (!pose.empty()) return;
        // Nothing realized yet (a restored or freshly prepared state): the action fields
        // as the observation shows them (the TCP pose), the gripper open.
        for (const auto& f : env.spec().action_schema->fields()) {
          if (f.dim == 1) {
            pose.push_back(-1.0);
          } else {
            const std::vector<double> v = env.Field(f.name);
            pose.insert(pose.end(), v.begin(), v.end());
          }
        }
      }
      std::vector<double> Act(const tasks::Env&) override {
        std::vector<double> a = pose;
        a.back() = -1.0;
        return a;
      }
    };
    return std::make_unique<C>();
  }

 private:
  std::string name_;
  nlohmann::json schema_ = {{"type", "object"}, {"additionalProperties", false}};
};

}  // namespace appl::testing

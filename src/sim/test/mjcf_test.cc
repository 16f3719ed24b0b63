#include "appl/sim/mjcf.h"

#include <gtest/gtest.h>

#include "appl/sim/model.h"

namespace appl::sim {
namespace {

TEST(MjcfTest, BuildsCompilableDocumentDeterministically) {
  auto build = [] {
    XmlElement root("mujoco");
    root.Set("model", "t");
    auto& body = root.Child("worldbody").Add("body");
    body.Set("name", "b").Set("pos", {0.1, 0.2, 1.0 / 3.0});
    body.Add("freejoint");
    body.Add("geom").Set("type", "sphere").Set("size", 0.05);
    return root.ToString();
  };
  const std::string a = build();
  EXPECT_EQ(a, build());
  EXPECT_NE(a.find("pos=\"0.1 0.2 0.3333333333333333\""), std::string::npos) << a;
  Model m = Model::FromXmlString(a);
  EXPECT_EQ(m->nbody, 2);
  EXPECT_DOUBLE_EQ(m->body_pos[3 + 2], 1.0 / 3.0);
}

TEST(MjcfTest, EscapesAttributesAndFindsByName) {
  XmlElement root("mujoco");
  root.Child("worldbody").Add("body").Set("name", "a<b").Add("site").Set("name", "s1");
  EXPECT_NE(root.ToString().find("a&lt;b"), std::string::npos);
  ASSERT_NE(root.FindByName("s1"), nullptr);
  EXPECT_EQ(root.FindByName("s1")->tag(), "site");
  EXPECT_EQ(root.FindByName("nope"), nullptr);
}

TEST(MjcfTest, YawQuatRotatesXTowardY) {
  const Eigen::Vector4d q = YawQuat(M_PI / 2);
  Eigen::Quaterniond e(q[0], q[1], q[2], q[3]);
  const Eigen::Vector3d v = e * Eigen::Vector3d::UnitX();
  EXPECT_NEAR(v.x(), 0, 1e-12);
  EXPECT_NEAR(v.y(), 1, 1e-12);
}

}  // namespace
}  // namespace appl::sim

// Tiny inline scenes for the sim tests (MuJoCo's own tests use this style).
#pragma once

namespace appl::sim::testing {

// A box falling onto a plane, a mocap body and one actuated slide: exercises contacts,
// mocap, ctrl and the constraint solver's warm start.
inline constexpr const char* kFallingBox = R"(
<mujoco model="falling_box">
  <option timestep="0.0025" solver="Newton" iterations="50" tolerance="1e-10" cone="elliptic"/>
  <visual><global offwidth="320" offheight="240"/></visual>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1"/>
    <camera name="front" pos="0 -1.2 0.6" xyaxes="1 0 0 0 0.45 0.9"/>
    <geom name="floor" type="plane" size="1 1 0.1" rgba="0.8 0.8 0.8 1"/>
    <body name="box" pos="0 0 0.3">
      <freejoint name="box_free"/>
      <geom name="box_geom" type="box" size="0.05 0.05 0.05" rgba="0.9 0.2 0.2 1" mass="0.5"/>
    </body>
    <body name="target" mocap="true" pos="0.2 0 0.1">
      <geom type="sphere" size="0.02" contype="0" conaffinity="0" rgba="0 1 0 1"/>
    </body>
    <body name="slider" pos="-0.3 0 0.1">
      <joint name="slide" type="slide" axis="1 0 0" damping="1"/>
      <geom type="box" size="0.03 0.03 0.03" rgba="0.2 0.2 0.9 1" mass="0.2"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="push" joint="slide" gear="1" ctrlrange="-1 1" ctrllimited="true"/>
  </actuator>
</mujoco>
)";

}  // namespace appl::sim::testing

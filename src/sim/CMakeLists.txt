appl_add_module(sim
  SOURCES model.cc mjcf.cc state.cc image.cc renderer.cc look.cc
  DEPS appl_core mujoco::mujoco PNG::PNG OpenGL::EGL OpenGL::OpenGL)

appl_add_test(sim_test LABEL unit
  SOURCES test/model_test.cc test/mjcf_test.cc test/state_test.cc test/image_test.cc
          test/renderer_test.cc
  DEPS appl_sim)

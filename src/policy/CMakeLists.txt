# LibTorch's headers are heavy: this module precompiles them in its own header, apart
# from the shared one of the other modules.
appl_add_module(policy
  SOURCES recipe.cc normalizer.cc dataset.cc prior_data.cc prior_check.cc unet.cc scheduler.cc network.cc package.cc serialize.cc optimizer.cc small_conv.cc
          blocked_conv.cc blocked_unet.cc
          trainer.cc policy.cc controller.cc rollout.cc bench.cc fit.cc
  DEPS appl_data appl_prior ${TORCH_LIBRARIES}
  PCH ${PROJECT_SOURCE_DIR}/include/appl/policy/pch.h)

# oneDNN directly (Debian libdnnl-dev: the same library LibTorch runs on) for the blocked
# sampling pass; see blocked_conv.h.  Found by header and library: the package's CMake
# config also demands OpenCL's development files, for a GPU engine this project never uses.
find_path(DNNL_INCLUDE_DIR oneapi/dnnl/dnnl.hpp REQUIRED)
find_library(DNNL_LIBRARY dnnl REQUIRED)
target_include_directories(appl_policy SYSTEM PRIVATE ${DNNL_INCLUDE_DIR})
target_link_libraries(appl_policy PRIVATE ${DNNL_LIBRARY})

# at::parallel_for is an OpenMP pragma in ATen's headers: the small-batch kernels must be
# compiled with OpenMP to run on several threads.
find_package(OpenMP REQUIRED COMPONENTS CXX)
# -fno-trapping-math and -fno-math-errno let the elementwise loops (the exponential's clamps
# and rounding, AdamW's square root) vectorize; nothing here reads floating-point
# exceptions or errno.
set_source_files_properties(small_conv.cc optimizer.cc PROPERTIES COMPILE_OPTIONS "${OpenMP_CXX_FLAGS};-fno-trapping-math;-fno-math-errno"
                                                   SKIP_PRECOMPILE_HEADERS ON)
target_link_libraries(appl_policy PUBLIC OpenMP::OpenMP_CXX)

appl_add_test(policy_test LABEL unit PCH_FROM appl_policy
  SOURCES test/recipe_test.cc test/normalizer_test.cc test/unet_test.cc test/scheduler_test.cc
          test/dataset_test.cc test/trainer_test.cc test/rollout_test.cc test/controller_test.cc test/optimizer_test.cc
  DEPS appl_policy)

cmake_minimum_required(VERSION 3.25)
project(appl VERSION 0.1.0 LANGUAGES C CXX)

# APPL: Agent Priors-guided Policy Learning.  One CMake target per module, in the
# dependency order written in docs/architecture.md: core -> sim -> tasks -> data -> prior -> policy
# -> agent -> eval;
# library (the Exp. 2 construction agent) depends on data; runtime (the Exp. 2 runtime agent)
# on library and exec.

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(APPL_BUILD_TESTS "Build the GoogleTest suites" ON)
option(APPL_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(APPL_PCH "Use precompiled headers" ON)

# No -ffast-math and no -march=native: replay must be bit-exact, and results must not
# depend on which x86-64 machine built the binary.
add_compile_options(-Wall -Wextra -Wno-unused-parameter)
# LibTorch's targets add this definition to whatever links them; defining it (to the
# compiler's own default) everywhere keeps one precompiled header valid for all targets.
add_compile_definitions(_GLIBCXX_USE_CXX11_ABI=1)

find_package(mujoco 2.2.2 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(PNG REQUIRED)
find_package(OpenSSL REQUIRED)
find_package(OpenGL REQUIRED COMPONENTS EGL OpenGL)
find_package(Threads REQUIRED)
find_package(Torch REQUIRED)  # LibTorch 1.13 (Debian libtorch-dev)

if(APPL_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  # Test-only headers (tests/support/appl/testing/*.h): only test executables link this
  # target, so no library or program can include them.
  add_library(appl_testing INTERFACE)
  target_include_directories(appl_testing INTERFACE ${PROJECT_SOURCE_DIR}/tests/support)
  target_link_libraries(appl_testing INTERFACE GTest::gtest)
endif()

include(cmake/appl_module.cmake)
# Paths the tests need (source tree, the built CLI) without a per-target -D, so that
# every target can share one precompiled header.
configure_file(cmake/test_config.h.in ${PROJECT_BINARY_DIR}/generated/appl/test_config.h @ONLY)

add_subdirectory(src/core)
add_subdirectory(src/sim)
add_subdirectory(src/tasks)
add_subdirectory(src/data)
add_subdirectory(src/prior)
add_subdirectory(src/policy)
add_subdirectory(src/agent)
add_subdirectory(src/exec)
add_subdirectory(src/library)
add_subdirectory(src/runtime)
add_subdirectory(src/eval)
add_subdirectory(apps/appl)

if(APPL_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(APPL_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()

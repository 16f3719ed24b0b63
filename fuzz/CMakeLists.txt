# The prior-program fuzzer: a separate project built with clang, libFuzzer, AddressSanitizer
# and UndefinedBehaviorSanitizer over the torch-free sources it exercises.  Build and run it
# with scripts/fuzz.sh; the corpus in fuzz/corpus/prior is replayed by prior_test.
cmake_minimum_required(VERSION 3.25)
project(appl_fuzz LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(nlohmann_json 3 REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenSSL REQUIRED)

set(ROOT ${CMAKE_CURRENT_SOURCE_DIR}/..)
add_executable(fuzz_prior
  fuzz_prior.cc prior_harness.cc
  ${ROOT}/src/prior/expr.cc ${ROOT}/src/prior/compile.cc ${ROOT}/src/prior/eval.cc
  ${ROOT}/src/prior/support.cc ${ROOT}/src/prior/describe.cc
  ${ROOT}/src/core/error.cc ${ROOT}/src/core/strings.cc ${ROOT}/src/core/schema.cc ${ROOT}/src/core/hash.cc)
target_include_directories(fuzz_prior PRIVATE ${ROOT}/include)
target_link_libraries(fuzz_prior PRIVATE nlohmann_json::nlohmann_json Eigen3::Eigen OpenSSL::Crypto)
set(SAN -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
target_compile_options(fuzz_prior PRIVATE -g -O1 ${SAN})
target_link_options(fuzz_prior PRIVATE ${SAN})

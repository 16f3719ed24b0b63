appl_add_module(core
  SOURCES error.cc rng.cc atomic_file.cc hash.cc strings.cc log.cc schema.cc parallel.cc file_lock.cc
  DEPS nlohmann_json::nlohmann_json Eigen3::Eigen mujoco::mujoco OpenSSL::Crypto Threads::Threads)

appl_add_test(core_test LABEL unit
  SOURCES test/error_test.cc test/rng_test.cc test/atomic_file_test.cc test/schema_test.cc
          test/strings_test.cc test/hash_test.cc test/file_lock_test.cc
  DEPS appl_core)

# Cross-module and CLI tests.
add_executable(cli_test cli_test.cc)
target_link_libraries(cli_test PRIVATE GTest::gtest GTest::gtest_main)
target_include_directories(cli_test PRIVATE ${PROJECT_BINARY_DIR}/generated)
add_dependencies(cli_test appl)
gtest_discover_tests(cli_test PROPERTIES LABELS integration DISCOVERY_TIMEOUT 60)

# The demonstration format as robomimic and diffusion_policy read it (h5py, Debian's
# python3-h5py).  Records two demonstrations and checks them.
add_test(NAME RobomimicLayout.PythonReaderAcceptsDemos
  COMMAND ${CMAKE_COMMAND} -E env APPL=$<TARGET_FILE:appl>
          bash ${CMAKE_CURRENT_SOURCE_DIR}/python/check_demos.sh ${CMAKE_CURRENT_BINARY_DIR}/robomimic)
set_tests_properties(RobomimicLayout.PythonReaderAcceptsDemos PROPERTIES LABELS integration)

# Expert success on all fresh and test states of every task (the foundation issue's
# acceptance bar).  A few minutes on 2 cores.
add_executable(expert_quality_test expert_quality_test.cc)
target_link_libraries(expert_quality_test PRIVATE appl_tasks GTest::gtest GTest::gtest_main)
appl_use_pch(expert_quality_test)
gtest_discover_tests(expert_quality_test PROPERTIES LABELS integration DISCOVERY_TIMEOUT 60)

# The diffusion-policy acceptance run: minutes of CPU training, hence `slow`.
add_executable(dp_end_to_end_test dp_end_to_end_test.cc)
target_link_libraries(dp_end_to_end_test PRIVATE appl_policy GTest::gtest GTest::gtest_main)
if(APPL_PCH)
  target_precompile_headers(dp_end_to_end_test REUSE_FROM appl_policy)
endif()
gtest_discover_tests(dp_end_to_end_test PROPERTIES LABELS slow TIMEOUT 1800 DISCOVERY_TIMEOUT 60)

# The shipped prior programs (priors/): B0/B1 per task and the language examples.
add_executable(prior_programs_test prior_programs_test.cc)
target_link_libraries(prior_programs_test PRIVATE appl_policy appl_testing GTest::gtest GTest::gtest_main)
target_include_directories(prior_programs_test PRIVATE ${PROJECT_BINARY_DIR}/generated)
if(APPL_PCH)
  target_precompile_headers(prior_programs_test REUSE_FROM appl_policy)
endif()
gtest_discover_tests(prior_programs_test PROPERTIES LABELS integration DISCOVERY_TIMEOUT 60)

# The long-horizon demonstrations: 12 per task, exact replay and replay through the IK.
# Recording all twelve of every task takes about 9 CPU-minutes, hence `slow` (the main job
# records and replays them too); the round trip of one file stays in the default run.
add_executable(panda_demos_test panda_demos_test.cc)
target_link_libraries(panda_demos_test PRIVATE appl_data GTest::gtest GTest::gtest_main)
appl_use_pch(panda_demos_test)
gtest_discover_tests(panda_demos_test TEST_FILTER "-Tasks/PandaTwelveDemosTest.*"
                     PROPERTIES LABELS integration DISCOVERY_TIMEOUT 60)
gtest_discover_tests(panda_demos_test TEST_FILTER "Tasks/PandaTwelveDemosTest.*"
                     PROPERTIES LABELS slow TIMEOUT 1800 DISCOVERY_TIMEOUT 60)

# appl exp1 with the LLM designer against a scripted local endpoint, then replayed
# offline to identical artifacts (python3 serves the endpoint; under a minute).
add_test(NAME Exp1Llm.LiveRunThenOfflineReplay
  COMMAND ${CMAKE_COMMAND} -E env APPL=$<TARGET_FILE:appl>
          bash ${CMAKE_CURRENT_SOURCE_DIR}/llm/exp1_llm.sh ${CMAKE_CURRENT_BINARY_DIR}/exp1_llm)
set_tests_properties(Exp1Llm.LiveRunThenOfflineReplay PROPERTIES LABELS integration TIMEOUT 600)

# appl exp2 --methods appl-llm (the LLM runtime agent) against the scripted endpoint on
# three drawer-exchange cases, then replayed offline by appl exp2 and appl compose to
# identical outcomes (about half a minute).
add_test(NAME Exp2Llm.LiveRunThenOfflineReplay
  COMMAND ${CMAKE_COMMAND} -E env APPL=$<TARGET_FILE:appl>
          bash ${CMAKE_CURRENT_SOURCE_DIR}/llm/exp2_llm.sh ${CMAKE_CURRENT_BINARY_DIR}/exp2_llm)
set_tests_properties(Exp2Llm.LiveRunThenOfflineReplay PROPERTIES LABELS integration TIMEOUT 600)

# Cross-module and CLI tests.
add_executable(cli_test cli_test.cc)
target_link_libraries(cli_test PRIVATE GTest::gtest GTest::gtest_main)
target_include_directories(cli_test PRIVATE ${PROJECT_BINARY_DIR}/generated)
add_dependencies(cli_test appl)
gtest_discover_tests(cli_test PROPERTIES LABELS integration DISCOVERY_TIMEOUT 60)

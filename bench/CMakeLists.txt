add_executable(bench_tasks bench_tasks.cc)
target_link_libraries(bench_tasks PRIVATE appl_tasks benchmark::benchmark)
appl_use_pch(bench_tasks)

add_executable(bench_prior bench_prior.cc)
target_link_libraries(bench_prior PRIVATE appl_prior appl_tasks benchmark::benchmark)
target_include_directories(bench_prior PRIVATE ${PROJECT_BINARY_DIR}/generated)  # APPL_SOURCE_DIR
appl_use_pch(bench_prior)

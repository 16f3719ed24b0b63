add_executable(bench_tasks bench_tasks.cc)
target_link_libraries(bench_tasks PRIVATE appl_tasks benchmark::benchmark)
appl_use_pch(bench_tasks)

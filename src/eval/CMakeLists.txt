# Experiment harnesses and statistics: the Exp. 1 protocol runner (design sessions, test
# evaluation, resumable caches, a worker pool), the paired stratified bootstrap, and the
# report (tables, intervals, plot); the Exp. 2 runner over a library's catalogue (methods,
# cached episodes, per-suite tables, exact McNemar tests).
appl_add_module(eval
  SOURCES bootstrap.cc exp1.cc exp1_condition.cc exp1_report.cc exp2.cc
  DEPS appl_agent appl_runtime)
if(APPL_PCH)
  set_target_properties(appl_eval PROPERTIES PRECOMPILE_HEADERS_REUSE_FROM appl_policy)
endif()

appl_add_test(eval_test LABEL unit PCH_FROM appl_policy
  SOURCES test/bootstrap_test.cc test/exp1_report_test.cc test/exp1_test.cc test/exp1_condition_test.cc test/exp2_test.cc
  DEPS appl_eval appl_testing)

# Prior programs: parser, compiler, evaluator, codecs (torch-free; depends on core only).
appl_add_module(prior
  SOURCES expr.cc compile.cc eval.cc support.cc describe.cc
  DEPS appl_core)

# The tests use the real task schemas, hence appl_tasks.
appl_add_test(prior_test LABEL unit
  SOURCES test/expr_test.cc test/program_test.cc test/support_test.cc
  DEPS appl_prior appl_tasks)

# Prior programs: parser, compiler, evaluator, codecs (torch-free; depends on core only).
appl_add_module(prior
  SOURCES expr.cc compile.cc compile_expr.cc eval.cc names.cc support.cc describe.cc
  DEPS appl_core)

# The tests use the real task schemas, hence appl_tasks.
appl_add_test(prior_test LABEL unit
  SOURCES test/expr_test.cc test/choices_test.cc test/program_test.cc test/args_test.cc test/support_test.cc test/fuzz_corpus_test.cc
          ${PROJECT_SOURCE_DIR}/fuzz/prior_harness.cc
  DEPS appl_prior appl_tasks)
if(TARGET prior_test)
  # The fuzz harness is shared with the libFuzzer target (fuzz/, scripts/fuzz.sh).
  target_include_directories(prior_test PRIVATE ${PROJECT_SOURCE_DIR}/fuzz)
endif()

# The executor (docs/exec.md): policy calls with typed arguments, durations and stop
# groups, run on one episode toward a case's goal.  Torch-free itself; the call's argument
# schemas are checked with the agent module's valijson validator.
appl_add_module(exec
  SOURCES call.cc policy.cc executor.cc
  DEPS appl_agent appl_tasks)
if(APPL_PCH)
  set_target_properties(appl_exec PROPERTIES PRECOMPILE_HEADERS_REUSE_FROM appl_policy)
endif()

appl_add_test(exec_test LABEL unit PCH_FROM appl_policy
  SOURCES test/executor_test.cc
  DEPS appl_exec)

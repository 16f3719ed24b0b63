# The runtime side of Exp. 2 (docs/runtime.md): the composer's catalogue of a skill
# library, the runtime agent's tools over one executor episode, and the embedded
# deterministic composer.  Above library and exec in the dependency order.
appl_add_module(runtime
  SOURCES catalogue.cc tools.cc composer.cc planner_skills.cc views.cc
  DEPS appl_library appl_exec)
if(APPL_PCH)
  set_target_properties(appl_runtime PROPERTIES PRECOMPILE_HEADERS_REUSE_FROM appl_policy)
endif()

appl_add_test(runtime_test LABEL unit PCH_FROM appl_policy
  SOURCES test/runtime_test.cc
  DEPS appl_runtime appl_testing)

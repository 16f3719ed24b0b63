# The runtime side of Exp. 2 (docs/runtime.md): the composer's catalogue of a skill
# library, the runtime agent's tools over one executor episode, and the embedded
# deterministic composer, and the LLM runtime agent.  Above library and exec in the dependency order.
# The runtime agent's prompt is embedded at build time (appl_embed_prompt).
appl_embed_prompt(${PROJECT_SOURCE_DIR}/prompts/runtime.md llm_prompt.cc.in ${CMAKE_CURRENT_BINARY_DIR}/llm_prompt.cc)

appl_add_module(runtime
  SOURCES catalogue.cc tools.cc composer.cc planner_skills.cc views.cc llm_agent.cc
          ${CMAKE_CURRENT_BINARY_DIR}/llm_prompt.cc
  DEPS appl_library appl_exec)
if(APPL_PCH)
  set_target_properties(appl_runtime PROPERTIES PRECOMPILE_HEADERS_REUSE_FROM appl_policy)
endif()

appl_add_test(runtime_test LABEL unit PCH_FROM appl_policy
  SOURCES test/runtime_test.cc
  DEPS appl_runtime appl_testing)

# The design session of Exp. 1: typed tools (argument schemas validated by valijson), the
# session's protocol and transcript, the frozen selection rule, the training evaluator,
# the embedded designer and the LLM designer (Chat Completions over libcurl, with record
# and replay).  Its headers are torch-free; it links appl_policy for the interface check
# and for the evaluator's training and rollouts.
find_package(valijson REQUIRED)
find_package(CURL REQUIRED)

# The designer prompt is embedded at build time (appl_embed_prompt).
appl_embed_prompt(${PROJECT_SOURCE_DIR}/prompts/designer.md llm_prompt.cc.in ${CMAKE_CURRENT_BINARY_DIR}/llm_prompt.cc)

appl_add_module(agent
  SOURCES tools.cc selection.cc options.cc session.cc session_phase.cc session_tools.cc session_feedback.cc
          session_transcript.cc designer.cc designer_analysis.cc training_evaluator.cc machine.cc
          llm_client.cc llm_parse.cc conversation.cc llm_designer.cc backend.cc ${CMAKE_CURRENT_BINARY_DIR}/llm_prompt.cc
  DEPS appl_policy appl_data appl_prior appl_tasks)
# valijson is header-only and used only inside the module's sources; libcurl likewise.
target_link_libraries(appl_agent PRIVATE valijson CURL::libcurl)
# machine.cc asks oneDNN (the library appl_policy and LibTorch run on) which ISA it uses.
target_include_directories(appl_agent SYSTEM PRIVATE ${DNNL_INCLUDE_DIR})
target_link_libraries(appl_agent PRIVATE ${DNNL_LIBRARY})
# appl_policy passes -fopenmp on to whatever links it, which invalidates the shared core
# header; reuse the policy module's precompiled header instead.
if(APPL_PCH)
  set_target_properties(appl_agent PROPERTIES PRECOMPILE_HEADERS_REUSE_FROM appl_policy)
endif()

appl_add_test(agent_test LABEL unit PCH_FROM appl_policy
  SOURCES test/tools_test.cc test/selection_test.cc test/session_test.cc test/designer_test.cc
          test/training_evaluator_test.cc test/llm_test.cc test/llm_parse_test.cc test/session_parts_test.cc
  DEPS appl_agent)

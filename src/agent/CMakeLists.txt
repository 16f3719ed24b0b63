# The design session of Exp. 1: typed tools (argument schemas validated by valijson), the
# session's protocol and transcript, the frozen selection rule, the training evaluator.
# Its headers are torch-free; it links appl_policy for the interface check and for the
# evaluator's training and rollouts.
find_package(valijson REQUIRED)

appl_add_module(agent
  SOURCES tools.cc selection.cc session.cc designer.cc training_evaluator.cc
  DEPS appl_policy appl_data appl_prior appl_tasks)
# valijson is header-only and used only inside the module's sources.
target_link_libraries(appl_agent PRIVATE valijson)
# appl_policy passes -fopenmp on to whatever links it, which invalidates the shared core
# header; reuse the policy module's precompiled header instead.
if(APPL_PCH)
  set_target_properties(appl_agent PROPERTIES PRECOMPILE_HEADERS_REUSE_FROM appl_policy)
endif()

appl_add_test(agent_test LABEL unit PCH_FROM appl_policy
  SOURCES test/tools_test.cc test/selection_test.cc test/session_test.cc test/designer_test.cc
          test/training_evaluator_test.cc
  DEPS appl_agent)

file(GLOB APPL_SINGLE_SKILL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/single/*.cc)
# The suite's shared code in panda/, each long-horizon task in its own folder below it.
file(GLOB_RECURSE APPL_PANDA_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/panda/*.cc)
list(FILTER APPL_PANDA_SOURCES EXCLUDE REGEX "/panda/test/")
appl_add_module(tasks
  SOURCES spec.cc env.cc layout.cc single_skill.cc gripper.cc scene.cc episode.cc evaluate.cc
          registry.cc
          ${APPL_SINGLE_SKILL_SOURCES} ${APPL_PANDA_SOURCES}
  DEPS appl_sim)

file(GLOB APPL_TASK_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test/*_test.cc
     ${CMAKE_CURRENT_SOURCE_DIR}/panda/test/*_test.cc)
appl_add_test(tasks_test LABEL unit SOURCES ${APPL_TASK_TESTS} DEPS appl_tasks)

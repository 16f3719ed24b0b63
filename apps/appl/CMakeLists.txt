file(GLOB APPL_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_executable(appl ${APPL_CLI_SOURCES})
target_link_libraries(appl PRIVATE appl_policy appl_agent appl_eval)
appl_use_pch(appl)

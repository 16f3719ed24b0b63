file(GLOB APPL_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_executable(appl ${APPL_CLI_SOURCES})
target_link_libraries(appl PRIVATE appl_policy appl_agent appl_exec appl_eval appl_library appl_runtime)
# appl_policy passes -fopenmp on to whatever links it, which invalidates the shared core
# header; reuse the policy module's precompiled header instead.
if(APPL_PCH)
  target_precompile_headers(appl REUSE_FROM appl_policy)
endif()

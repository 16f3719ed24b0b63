# Helpers that give every module the same shape:
#   appl_add_module(<name> SOURCES ... DEPS ...)      -> library target appl_<name>
#   appl_add_test(<exe> LABEL unit|integration|slow SOURCES ... DEPS ...)
#                                                     -> test executable (links appl_testing)
#
# Precompiled headers: appl_core compiles include/appl/core/pch.h once and every other
# target reuses it (same flags everywhere), which keeps a clean 2-core build short.

function(appl_add_module name)
  cmake_parse_arguments(M "" "PCH" "SOURCES;DEPS" ${ARGN})
  add_library(appl_${name} STATIC ${M_SOURCES})
  target_include_directories(appl_${name} PUBLIC ${PROJECT_SOURCE_DIR}/include)
  target_link_libraries(appl_${name} PUBLIC ${M_DEPS})
  if(M_PCH AND APPL_PCH)
    # a module with heavy headers of its own precompiles them separately
    target_precompile_headers(appl_${name} PRIVATE ${M_PCH})
  else()
    appl_use_pch(appl_${name})
  endif()
endfunction()

function(appl_use_pch target)
  if(NOT APPL_PCH)
    return()
  endif()
  if(target STREQUAL "appl_core")
    target_precompile_headers(appl_core PRIVATE ${PROJECT_SOURCE_DIR}/include/appl/core/pch.h)
  else()
    target_precompile_headers(${target} REUSE_FROM appl_core)
  endif()
endfunction()

function(appl_add_test exe)
  cmake_parse_arguments(T "" "LABEL;PCH_FROM" "SOURCES;DEPS" ${ARGN})
  if(NOT APPL_BUILD_TESTS)
    return()
  endif()
  add_executable(${exe} ${T_SOURCES})
  target_link_libraries(${exe} PRIVATE ${T_DEPS} appl_testing GTest::gtest GTest::gtest_main)
  target_include_directories(${exe} PRIVATE ${PROJECT_BINARY_DIR}/generated)
  if(T_PCH_FROM AND APPL_PCH)
    target_precompile_headers(${exe} REUSE_FROM ${T_PCH_FROM})
  else()
    appl_use_pch(${exe})
  endif()
  gtest_discover_tests(${exe}
    PROPERTIES LABELS ${T_LABEL}
    DISCOVERY_TIMEOUT 60)
endfunction()

# appl_embed_prompt(<prompt.md> <template.cc.in> <output.cc>): configures <template> with
# the prompt's text in @APPL_PROMPT_TEXT@, so a binary names one exact prompt (its SHA-256
# goes into every llm.jsonl header).  Editing the prompt re-runs the configure step.
function(appl_embed_prompt prompt template output)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${prompt})
  file(READ ${prompt} APPL_PROMPT_TEXT)
  string(FIND "${APPL_PROMPT_TEXT}" "@" at)
  string(FIND "${APPL_PROMPT_TEXT}" ")appl_prompt" delim)
  if(NOT at EQUAL -1 OR NOT delim EQUAL -1)
    message(FATAL_ERROR "${prompt}: may not contain '@' or ')appl_prompt' (they break the embedding)")
  endif()
  configure_file(${template} ${output} @ONLY)
endfunction()

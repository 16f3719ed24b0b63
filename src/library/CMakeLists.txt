appl_add_module(library
  SOURCES events.cc pieces.cc describe.cc segmenter.cc segmentation.cc skill_data.cc verify.cc prior_design.cc library.cc
  DEPS appl_data appl_exec)
if(APPL_PCH)
  set_target_properties(appl_library PROPERTIES PRECOMPILE_HEADERS_REUSE_FROM appl_policy)
endif()

appl_add_test(library_test LABEL unit PCH_FROM appl_policy
  SOURCES test/events_test.cc test/segmentation_test.cc test/segmenter_test.cc test/skill_data_test.cc test/prior_design_test.cc test/library_test.cc
  DEPS appl_library appl_testing)

appl_add_module(library
  SOURCES events.cc pieces.cc describe.cc segmenter.cc segmentation.cc
  DEPS appl_data)

appl_add_test(library_test LABEL unit
  SOURCES test/events_test.cc test/segmentation_test.cc test/segmenter_test.cc
  DEPS appl_library)

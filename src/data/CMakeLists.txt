appl_add_module(data
  SOURCES hdf5.cc demos.cc replay.cc
  DEPS appl_tasks HDF5::HDF5)

appl_add_test(data_test LABEL unit
  SOURCES test/hdf5_test.cc test/demos_test.cc
  DEPS appl_data)

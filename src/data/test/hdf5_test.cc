#include "appl/data/hdf5.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "appl/testing/expect_throws.h"

namespace appl::data::h5 {
namespace {
namespace fs = std::filesystem;

fs::path Tmp(const std::string& name) { return fs::temp_directory_path() / ("appl_h5_" + name); }

TEST(Hdf5Test, RoundTripDatasetsAndAttributes) {
  const fs::path p = Tmp("roundtrip.h5");
  {
    File f = File::Create(p);
    Group g = f.root().CreateGroup("data");
    const std::vector<double> m = {1.5, -2.0, 1.0 / 3.0, 4.0, 5.0, 6.25};
    g.WriteMatrix("m", m.data(), 2, 3);
    g.WriteVector("v", {0.1, 0.2});
    g.WriteFixedStrings("names", {"demo_0", "demo_10"});
    g.SetAttr("s", "hello");
    g.SetAttr("i", int64_t{-42});
    g.SetAttr("d", 0.125);
    g.SetAttr("arr", std::vector<double>{1, 2, 3});
    g.SetAttr("s", "replaced");
    f.Close();
  }
  File f = File::OpenReadOnly(p);
  Group g = f.root().OpenGroup("data");
  const Matrix m = g.ReadMatrix("m");
  EXPECT_EQ(m.rows, 2);
  EXPECT_EQ(m.cols, 3);
  EXPECT_EQ(m.values[2], 1.0 / 3.0);
  EXPECT_EQ(g.ReadMatrix("v").cols, 1);
  EXPECT_EQ(g.ReadFixedStrings("names"), (std::vector<std::string>{"demo_0", "demo_10"}));
  EXPECT_EQ(g.GetStringAttr("s"), "replaced");
  EXPECT_EQ(g.GetIntAttr("i"), -42);
  EXPECT_EQ(g.GetDoubleAttr("d"), 0.125);
  EXPECT_EQ(g.GetDoublesAttr("arr"), (std::vector<double>{1, 2, 3}));
  EXPECT_EQ(g.Children(), (std::vector<std::string>{"m", "names", "v"}));
}

TEST(Hdf5Test, MissingObjectsAreNamed) {
  const fs::path p = Tmp("missing.h5");
  {
    File f = File::Create(p);
    f.root().CreateGroup("data");
    f.Close();
  }
  File f = File::OpenReadOnly(p);
  Group g = f.root().OpenGroup("data");
  APPL_EXPECT_THROWS_MESSAGE(g.ReadMatrix("actions"), Error, "/data/actions: dataset is missing");
  APPL_EXPECT_THROWS_MESSAGE(g.GetIntAttr("total"), Error, "/data/total: attribute is missing");
  APPL_EXPECT_THROWS_MESSAGE(f.root().OpenGroup("mask"), Error, "/mask: group is missing");
}

TEST(Hdf5Test, MissingGarbageAndTruncatedFilesAreRejected) {
  APPL_EXPECT_THROWS_MESSAGE(File::OpenReadOnly(Tmp("nope.h5")), Error, "does not exist");
  const fs::path garbage = Tmp("garbage.h5");
  std::ofstream(garbage) << "this is not HDF5";
  APPL_EXPECT_THROWS_MESSAGE(File::OpenReadOnly(garbage), Error, "is not an HDF5 file");
  // A truncated file: keep the first 100 bytes of a valid one.
  const fs::path full = Tmp("full.h5");
  {
    File f = File::Create(full);
    std::vector<double> big(10000, 1.0);
    f.root().CreateGroup("data").WriteMatrix("x", big.data(), 100, 100);
    f.Close();
  }
  const fs::path cut = Tmp("cut.h5");
  fs::copy_file(full, cut, fs::copy_options::overwrite_existing);
  fs::resize_file(cut, 100);
  EXPECT_THROW(
      {
        File f = File::OpenReadOnly(cut);
        f.root().OpenGroup("data").ReadMatrix("x");
      },
      Error);
}

}  // namespace
}  // namespace appl::data::h5

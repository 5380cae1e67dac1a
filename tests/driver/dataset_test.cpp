#include "driver/core/dataset.hpp"

#include <gtest/gtest.h>
#include <hdf5.h>

#include <cmath>
#include <filesystem>

#include "driver/core/process.hpp"
#include "tests/driver/test_util.hpp"

namespace perceptfoam {
namespace {

std::vector<Sample> makeSamples(size_t n, size_t nTaps) {
  std::vector<Sample> samples;
  for (size_t i = 0; i < n; ++i) {
    Sample s;
    s.time = double(i + 1) / 10;
    s.agentY = 0.01 * double(i);
    s.obstacleY = -0.02 * double(i);
    s.agentCd = 1.0 + 1e-3 * double(i);
    s.agentCl = std::sin(double(i));
    s.obstacleCd = 1.3;
    s.obstacleCl = -std::sin(double(i));
    for (size_t t = 0; t < nTaps; ++t) s.p.push_back(std::cos(double(i * nTaps + t)));
    samples.push_back(s);
  }
  return samples;
}

std::string errorOf(const std::string& path) {
  try {
    readDataSet(path);
  } catch (const DataSetError& error) {
    return error.what();
  }
  return "";
}

TEST(DataSet, RoundTripIsExact) {
  TempFolder folder;
  std::string path = folder.file("train.h5");
  nlohmann::json manifest = {{"seed", 7}, {"config", {{"Re", 100}}}, {"note", "Ä unicode"}};
  std::vector<Sample> samples = makeSamples(37, 16);
  DataSet written = dataSetFromSamples(samples, 16, manifest);
  writeDataSet(path, written);
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
  DataSet read = readDataSet(path);
  ASSERT_EQ(read.size(), 37u);
  EXPECT_EQ(read.nTaps, 16u);
  EXPECT_EQ(read.time, written.time);
  EXPECT_EQ(read.agentY, written.agentY);
  EXPECT_EQ(read.obstacleY, written.obstacleY);
  EXPECT_EQ(read.agentCd, written.agentCd);
  EXPECT_EQ(read.agentCl, written.agentCl);
  EXPECT_EQ(read.obstacleCd, written.obstacleCd);
  EXPECT_EQ(read.obstacleCl, written.obstacleCl);
  EXPECT_EQ(read.p, written.p);
  EXPECT_EQ(read.manifest, manifest);
  EXPECT_EQ(read.pressure(3, 5), float(std::cos(3.0 * 16 + 5)));
}

TEST(DataSet, EmptyAndNanColumnsRoundTrip) {
  TempFolder folder;
  std::string path = folder.file("empty.h5");
  writeDataSet(path, dataSetFromSamples({}, 200, nlohmann::json::object()));
  DataSet empty = readDataSet(path);
  EXPECT_EQ(empty.size(), 0u);
  EXPECT_EQ(empty.nTaps, 200u);
  std::vector<Sample> samples = makeSamples(3, 8);
  for (Sample& s : samples) s.obstacleY = s.obstacleCd = s.obstacleCl = NAN;  // single cylinder
  writeDataSet(path, dataSetFromSamples(samples, 8, {}));  // replaces the old file
  DataSet single = readDataSet(path);
  ASSERT_EQ(single.size(), 3u);
  EXPECT_TRUE(std::isnan(single.obstacleY[2]));
}

TEST(DataSet, H5pyReadsItWithoutOurCode) {
  if (!captureOutput({PERCEPTFOAM_TEST_PYTHON, "-c", "import h5py"}, 30)) {
    GTEST_SKIP() << "h5py is not installed for " << PERCEPTFOAM_TEST_PYTHON;
  }
  TempFolder folder;
  std::string path = folder.file("test1.h5");
  writeDataSet(path, dataSetFromSamples(makeSamples(12, 200), 200, {{"seed", 3}}));
  std::string script =
      "import h5py, json, sys, math\n"
      "f = h5py.File(sys.argv[1], 'r')\n"
      "print(f['p'].shape, f['p'].dtype, f['time'].shape, f['time'].dtype)\n"
      "print(sorted(f.keys()))\n"
      "print(json.loads(f.attrs['manifest'])['seed'], f.attrs['format'])\n"
      "print(repr(float(f['time'][11])), float(f['p'][2, 7]) == float(__import__('numpy')"
      ".float32(math.cos(2 * 200 + 7))))\n";
  std::optional<std::string> output =
      captureOutput({PERCEPTFOAM_TEST_PYTHON, "-c", script, path}, 60);
  ASSERT_TRUE(output.has_value());
  EXPECT_EQ(*output,
            "(12, 200) float32 (12,) float64\n"
            "['agent_cd', 'agent_cl', 'agent_y', 'obstacle_cd', 'obstacle_cl', 'obstacle_y', 'p', "
            "'time']\n"
            "3 perceptfoam dataset v1\n"
            "1.2 True\n");
}

// Rewrites one dataset of an existing file (to build broken files).
void replaceDataset(const std::string& path, const char* name, std::vector<hsize_t> dims) {
  hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(file, 0);
  H5Ldelete(file, name, H5P_DEFAULT);
  if (!dims.empty()) {
    hid_t space = H5Screate_simple(int(dims.size()), dims.data(), nullptr);
    hid_t set =
        H5Dcreate2(file, name, H5T_IEEE_F64LE, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    H5Dclose(set);
    H5Sclose(space);
  }
  H5Fclose(file);
}

TEST(DataSet, BrokenFilesGiveClearErrors) {
  TempFolder folder;
  std::string path = folder.file("bad.h5");
  DataSet data = dataSetFromSamples(makeSamples(10, 8), 8, {});

  writeDataSet(path, data);
  replaceDataset(path, "agent_cd", {});
  EXPECT_EQ(errorOf(path), path + ": missing dataset 'agent_cd'");

  writeDataSet(path, data);
  replaceDataset(path, "obstacle_y", {9});
  EXPECT_EQ(errorOf(path), path + ": dataset 'obstacle_y' has shape (9,), expected (10,)");

  writeDataSet(path, data);
  replaceDataset(path, "p", {10, 8, 2});
  EXPECT_EQ(errorOf(path), path + ": dataset 'p' has shape (10, 8, 2), expected (10, nTaps)");

  writeDataSet(path, data);
  replaceDataset(path, "p", {11, 8});
  EXPECT_EQ(errorOf(path), path + ": dataset 'p' has shape (11, 8), expected (10, nTaps)");

  writeText(path, "not hdf5 at all");
  EXPECT_EQ(errorOf(path).rfind(path + ": not a readable HDF5 file, truncated or corrupted", 0), 0u)
      << errorOf(path);

  writeDataSet(path, data);
  std::filesystem::resize_file(path, std::filesystem::file_size(path) / 2);
  EXPECT_EQ(errorOf(path).rfind(path + ": ", 0), 0u) << errorOf(path);

  EXPECT_EQ(errorOf(folder.file("none.h5")), folder.file("none.h5") + ": no such data-set file");
}

TEST(DataSet, WriterRejectsInconsistentColumnsAndReportsFailures) {
  TempFolder folder;
  DataSet data = dataSetFromSamples(makeSamples(4, 8), 8, {});
  data.agentCl.pop_back();
  try {
    writeDataSet(folder.file("x.h5"), data);
    FAIL();
  } catch (const DataSetError& error) {
    EXPECT_EQ(std::string(error.what()),
              folder.file("x.h5") + ": column 'agent_cl' has 3 values, 'time' has 4");
  }
  std::string nowhere = folder.file("missing/folder/x.h5");
  data = dataSetFromSamples(makeSamples(4, 8), 8, {});
  try {
    writeDataSet(nowhere, data);
    FAIL();
  } catch (const DataSetError& error) {
    EXPECT_EQ(std::string(error.what()).rfind(nowhere + ".tmp: cannot write the file", 0), 0u)
        << error.what();
  }
  EXPECT_FALSE(std::filesystem::exists(nowhere));
  std::vector<Sample> wrongTaps = makeSamples(2, 8);
  EXPECT_THROW(dataSetFromSamples(wrongTaps, 200, {}), DataSetError);
}

}  // namespace
}  // namespace perceptfoam

namespace perceptfoam {
namespace {

TEST(DataSet, SamplesOverloadInfersTheTapCount) {
  TempFolder folder;
  std::string path = folder.file("s.h5");
  writeDataSet(path, makeSamples(5, 12), {{"k", 1}});
  DataSet read = readDataSet(path);
  EXPECT_EQ(read.size(), 5u);
  EXPECT_EQ(read.nTaps, 12u);
  EXPECT_EQ(read.manifest["k"], 1);
}

}  // namespace
}  // namespace perceptfoam

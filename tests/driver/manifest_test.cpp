#include "driver/core/manifest.hpp"

#include <gtest/gtest.h>

#include <regex>

#include "driver/core/process.hpp"
#include "tests/driver/test_util.hpp"

namespace perceptfoam {
namespace {

TEST(Manifest, RecordsConfigSeedVersionsAndProvenance) {
  nlohmann::json config = {{"Re", 100}};
  nlohmann::json m = makeManifest(config, 42, {"driver", "dataset", "--config", "a.json"});
  EXPECT_EQ(m["format"], "perceptfoam manifest v1");
  EXPECT_EQ(m["config"], config);
  EXPECT_EQ(m["seed"], 42);
  EXPECT_EQ(m["perceptfoamVersion"], PERCEPTFOAM_VERSION);
  EXPECT_EQ(m["commandLine"], nlohmann::json({"driver", "dataset", "--config", "a.json"}));
  EXPECT_TRUE(std::regex_match(m["createdUtc"].get<std::string>(),
                               std::regex(R"(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ)")));
  EXPECT_FALSE(m["hostname"].get<std::string>().empty());
  EXPECT_EQ(m["compiler"].get<std::string>().rfind("GCC ", 0) == 0 ||
                m["compiler"].get<std::string>().rfind("Clang ", 0) == 0,
            true);
  EXPECT_TRUE(
      std::regex_match(m["hdf5Version"].get<std::string>(), std::regex(R"(\d+\.\d+\.\d+)")));
  EXPECT_TRUE(makeManifest(config, std::nullopt, {})["seed"].is_null());

  // The git revision is the source tree's HEAD when git and the checkout are available.
  std::optional<std::string> head =
      captureOutput({"git", "-C", PERCEPTFOAM_SOURCE_DIR, "rev-parse", "HEAD"});
  if (head) {
    EXPECT_EQ(m["git"]["revision"].get<std::string>() + "\n", *head);
    EXPECT_TRUE(m["git"]["dirty"].is_boolean());
  } else {
    EXPECT_EQ(m["git"]["revision"], "unknown");
  }
  // The OpenFOAM version is dpkg's, when the package is installed.
  std::optional<std::string> openfoam =
      captureOutput({"dpkg-query", "-W", "-f=${Version}", "openfoam"});
  if (openfoam) {
    EXPECT_EQ(m["openfoamVersion"], *openfoam);
  } else {
    EXPECT_TRUE(m["openfoamVersion"].is_null());
  }
}

TEST(Manifest, GitRevisionOutsideACheckoutIsUnknown) {
  TempFolder folder;
  GitRevision git = gitRevision(folder.path());
  EXPECT_EQ(git.revision, "unknown");
  EXPECT_FALSE(git.dirty.has_value());
  EXPECT_FALSE(debianPackageVersion("perceptfoam-no-such-package").has_value());
}

TEST(Manifest, JsonIsWrittenAtomicallyAndReadBack) {
  TempFolder folder;
  std::string path = folder.file("manifest.json");
  nlohmann::json value = {{"a", 1}, {"b", {1.5, "x"}}};
  writeJsonAtomically(path, value);
  EXPECT_EQ(readText(path), value.dump(2) + "\n");
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
  EXPECT_EQ(readJsonFile(path), value);
  writeJsonAtomically(path, {{"a", 2}});  // replaces
  EXPECT_EQ(readJsonFile(path)["a"], 2);
  writeText(path, "{ broken");
  try {
    readJsonFile(path);
    FAIL();
  } catch (const std::runtime_error& error) {
    EXPECT_EQ(std::string(error.what()).rfind(path + ": not valid JSON: ", 0), 0u);
  }
  EXPECT_THROW(writeJsonAtomically(folder.file("no/such/dir/m.json"), value), std::runtime_error);
  EXPECT_THROW(readJsonFile(folder.file("none.json")), std::runtime_error);
}

}  // namespace
}  // namespace perceptfoam

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/common/errors.h"
#include "test_util.h"

namespace fs = std::filesystem;
using namespace mirrorcap;

namespace {
fs::path TempDir(const std::string& name) { return test_util::ScratchDir(name); }
}  // namespace

TEST(AtomicFile, WritesAndReplaces) {
  fs::path dir = TempDir("atomic");
  fs::path file = dir / "a.json";
  WriteJsonAtomic(file, {{"x", 1}});
  EXPECT_EQ(ReadJsonFile(file)["x"], 1);
  WriteJsonAtomic(file, {{"x", 2}});
  EXPECT_EQ(ReadJsonFile(file)["x"], 2);
  // No temporary files are left behind.
  int count = 0;
  for (auto& e : fs::directory_iterator(dir)) { (void)e; ++count; }
  EXPECT_EQ(count, 1);
  fs::remove_all(dir);
}

TEST(AtomicFile, FailedWriterLeavesOldFileIntact) {
  fs::path dir = TempDir("atomic_fail");
  fs::path file = dir / "b.txt";
  WriteFileAtomic(file, "old");
  EXPECT_THROW(WriteFileAtomicWith(file,
                                   [](const fs::path& tmp) {
                                     std::ofstream(tmp) << "half";
                                     throw InputError("boom");
                                   }),
               InputError);
  std::ifstream in(file);
  std::string s;
  in >> s;
  EXPECT_EQ(s, "old");
  int count = 0;
  for (auto& e : fs::directory_iterator(dir)) { (void)e; ++count; }
  EXPECT_EQ(count, 1);
  fs::remove_all(dir);
}

TEST(AtomicFile, MissingFolderIsAnInputError) {
  EXPECT_THROW(WriteFileAtomic("/nonexistent_mirrorcap_dir/x.txt", "x"), InputError);
}

TEST(ReadJson, NamesTheFileOnError) {
  fs::path dir = TempDir("json");
  fs::path file = dir / "bad.json";
  std::ofstream(file) << "{ not json";
  try {
    ReadJsonFile(file);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.json"), std::string::npos);
  }
  EXPECT_THROW(ReadJsonFile(dir / "missing.json"), InputError);
  fs::remove_all(dir);
}

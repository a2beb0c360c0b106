#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/common/input_limits.h"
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

// Issue 18: bounded nesting, numbers beyond double range and long inputs give one short
// InputError naming the file (and the field), never a crash or an internal error.
TEST(ReadJson, RefusesDeepNestingAndHugeNumbersNamingTheField) {
  fs::path dir = TempDir("json_limits");
  auto message = [&](const std::string& text) {
    const fs::path file = dir / "in.json";
    std::ofstream(file, std::ios::binary | std::ios::trunc) << text;
    try {
      ReadJsonFile(file);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("(accepted)");
  };
  const std::string deep = std::string(100000, '[') + std::string(100000, ']');
  std::string m = message(deep);
  EXPECT_NE(m.find("in.json"), std::string::npos) << m;
  EXPECT_NE(m.find("deeper than 64"), std::string::npos) << m;
  EXPECT_LT(m.size(), 400u);
  // 64 levels are fine.
  EXPECT_EQ(message(std::string(64, '[') + std::string(64, ']')), "(accepted)");

  m = message(R"({"camera":{"fx":1e400}})");
  EXPECT_NE(m.find("in.json"), std::string::npos) << m;
  EXPECT_NE(m.find("camera.fx"), std::string::npos) << m;
  EXPECT_NE(m.find("1e400"), std::string::npos) << m;
  m = message(R"({"views":[{"polygon":[[0,0],[1,-1E+999]]}]})");
  EXPECT_NE(m.find("views[0].polygon[1][1]"), std::string::npos) << m;
  EXPECT_EQ(message(R"({"a":1e300,"b":-2.5e-400,"s":"1e400 [[[["})"), "(accepted)");

  // A long bad token is not echoed whole.
  m = message("{\"a\": \"" + std::string(1 << 20, 'x'));
  EXPECT_NE(m.find("in.json"), std::string::npos);
  EXPECT_LT(m.size(), 600u);
  m = message("{\"a\": " + std::string(1 << 20, '1') + "}");
  EXPECT_LT(m.size(), 600u) << m.substr(0, 600);
  fs::remove_all(dir);
}

TEST(InputLimits, QuoteInputCutsAndEscapes) {
  EXPECT_EQ(QuoteInput("abc"), "'abc'");
  EXPECT_EQ(QuoteInput(std::string("a\0b\n", 4)), "'a\\x00b\\x0a'");
  const std::string q = QuoteInput(std::string(2000000, 'x'), 10);
  EXPECT_EQ(q, "'xxxxxxxxxx...' (2000000 bytes)");
}

TEST(InputLimits, ImageHeaderSizeOfAClaimedHugePng) {
  fs::path dir = TempDir("image_header");
  // A PNG signature and an IHDR chunk claiming 60000 x 60000 (no image data).
  const unsigned char png[] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n', 0, 0, 0, 13,
                               'I', 'H', 'D', 'R', 0, 0, 0xEA, 0x60, 0, 0, 0xEA, 0x60,
                               8, 2, 0, 0, 0, 0, 0, 0, 0};
  std::ofstream(dir / "big.png", std::ios::binary).write(reinterpret_cast<const char*>(png), sizeof png);
  int w = 0, h = 0;
  ASSERT_TRUE(ReadImageHeaderSize(dir / "big.png", &w, &h));
  EXPECT_EQ(w, 60000);
  EXPECT_EQ(h, 60000);
  try {
    CheckImageHeaderSize(dir / "big.png", "frame 0");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("big.png: frame 0 is 60000x60000"), std::string::npos) << e.what();
  }
  std::ofstream(dir / "junk.png") << "not an image";
  EXPECT_FALSE(ReadImageHeaderSize(dir / "junk.png", &w, &h));
  EXPECT_NO_THROW(CheckImageHeaderSize(dir / "junk.png"));
  fs::remove_all(dir);
}

#include "model/util/file_util.h"

#include <filesystem>

#include "gtest/gtest.h"
#include "tests/unit/status_testing.h"

namespace dtfcn {
namespace {

namespace fs = std::filesystem;

fs::path TempDir() {
  fs::path dir = fs::path(::testing::TempDir()) / ("file_util_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir;
}

TEST(FileUtilTest, WriteThenReadBack) {
  const std::string path = (TempDir() / "a.txt").string();
  ASSERT_OK(WriteFileAtomically(path, "hello\n"));
  auto read = ReadFile(path);
  ASSERT_OK(read);
  EXPECT_EQ(*read, "hello\n");
  ASSERT_OK(WriteFileAtomically(path, "replaced"));
  EXPECT_EQ(*ReadFile(path), "replaced");
  // No temporary file is left behind.
  int files = 0;
  for (const auto& entry : fs::directory_iterator(TempDir())) files += entry.path().filename() != "" ? 1 : 0;
  EXPECT_EQ(files, 1);
}

TEST(FileUtilTest, MissingFileIsNotFound) {
  auto read = ReadFile((TempDir() / "nope").string());
  EXPECT_EQ(read.status().code(), absl::StatusCode::kNotFound);
}

TEST(FileUtilTest, SizeLimitIsResourceExhausted) {
  const std::string path = (TempDir() / "big.txt").string();
  ASSERT_OK(WriteFileAtomically(path, std::string(100, 'x')));
  EXPECT_EQ(ReadFile(path, 99).status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_OK(ReadFile(path, 100));
}

TEST(FileUtilTest, WriteIntoMissingFolderFails) {
  auto status = WriteFileAtomically((TempDir() / "no" / "such" / "dir.txt").string(), "x");
  EXPECT_EQ(status.code(), absl::StatusCode::kNotFound) << status;
}

}  // namespace
}  // namespace dtfcn

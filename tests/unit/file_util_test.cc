#include "model/util/file_util.h"

#include <filesystem>
#include <thread>
#include <vector>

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

TEST(FileUtilTest, ThreadsWritingOneFileNeverShareATemporaryFile) {
  // Each write has its own temporary sibling: with one name per process,
  // a thread's rename could take another's half-written file, or find none.
  const fs::path dir = TempDir() / "concurrent";
  fs::create_directories(dir);
  const std::string path = (dir / "state.json").string();
  const std::string a(100000, 'a'), b(100000, 'b');
  std::vector<absl::Status> failures[2];
  std::thread writers[2];
  for (int w = 0; w < 2; ++w) {
    writers[w] = std::thread([&, w] {
      for (int i = 0; i < 50; ++i) {
        if (absl::Status s = WriteFileAtomically(path, w == 0 ? a : b); !s.ok()) failures[w].push_back(s);
      }
    });
  }
  for (std::thread& t : writers) t.join();
  EXPECT_TRUE(failures[0].empty()) << failures[0].front();
  EXPECT_TRUE(failures[1].empty()) << failures[1].front();
  const std::string last = *ReadFile(path);
  EXPECT_TRUE(last == a || last == b) << "a whole file, never a mix";
  int files = 0;
  for (const auto& entry : fs::directory_iterator(dir)) files += entry.is_regular_file() ? 1 : 0;
  EXPECT_EQ(files, 1) << "no temporary file left";
}

TEST(FileUtilTest, SubfolderNamesListsFoldersOnly) {
  const fs::path dir = TempDir() / "listing";
  fs::create_directories(dir / "b");
  fs::create_directories(dir / "a");
  ASSERT_OK(WriteFileAtomically((dir / "file").string(), "x"));
  EXPECT_EQ(SubfolderNames(dir.string()), (std::vector<std::string>{"a", "b"}));
  EXPECT_TRUE(SubfolderNames((dir / "missing").string()).empty()) << "an unreadable folder lists nothing";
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

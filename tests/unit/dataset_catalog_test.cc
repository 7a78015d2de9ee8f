#include "server/trainer/dataset_catalog.h"

#include <filesystem>

#include "gtest/gtest.h"
#include "model/io/dataset.h"
#include "model/synth/synth.h"
#include "model/util/file_util.h"
#include "tests/unit/status_testing.h"

namespace dtfcn::server {
namespace {

namespace fs = std::filesystem;

class DatasetCatalogTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::path(::testing::TempDir()) / "dataset_catalog_test";
    fs::remove_all(root_);
    fs::create_directories(root_);
    SynthOptions options;
    options.num_sequences = 3;
    options.min_frames = 120;
    options.max_frames = 150;
    ASSERT_OK(WriteSynthDataset((root_ / "walks").string(), options, "test"));
  }
  void TearDown() override { fs::remove_all(root_); }
  fs::path root_;
};

// A dataset is parsed and hashed once; later calls, and a restarted trainer
// (a new catalog), answer from the summary while the manifest is unchanged.
TEST_F(DatasetCatalogTest, LoadsADatasetOnceAndTrustsItsSummaryWhileTheManifestStands) {
  DatasetCatalog catalog(root_.string());
  auto first = catalog.Summary("walks");
  ASSERT_OK(first);
  EXPECT_EQ(first->num_sequences(), 3);
  EXPECT_EQ(first->num_joints(), 31);
  EXPECT_EQ(first->frame_rate(), 60);
  EXPECT_EQ(first->fingerprint().size(), 64u);
  EXPECT_EQ(catalog.loads(), 1);
  for (int i = 0; i < 50; ++i) ASSERT_OK(catalog.Summary("walks"));
  ASSERT_EQ(catalog.List().size(), 1u);
  EXPECT_EQ(catalog.loads(), 1) << "every call parsed the dataset again";
  EXPECT_TRUE(fs::exists(root_ / "walks" / kDatasetSummaryFile));

  DatasetCatalog restarted(root_.string());
  auto again = restarted.Summary("walks");
  ASSERT_OK(again);
  EXPECT_EQ(restarted.loads(), 0) << "the summary file was not used";
  EXPECT_EQ(again->fingerprint(), first->fingerprint());

  // A changed manifest (here: a take dropped) is loaded again, and its figures change.
  auto manifest = ReadManifest((root_ / "walks").string());
  ASSERT_OK(manifest);
  manifest->mutable_sequences()->RemoveLast();
  ASSERT_OK(WriteManifest((root_ / "walks").string(), *manifest));
  auto changed = restarted.Summary("walks");
  ASSERT_OK(changed);
  EXPECT_EQ(restarted.loads(), 1);
  EXPECT_EQ(changed->num_sequences(), 2);
  EXPECT_NE(changed->fingerprint(), first->fingerprint());
}

TEST_F(DatasetCatalogTest, AForgedOrBrokenSummaryIsNotTrustedAndMissingDatasetsAreNotFound) {
  DatasetCatalog catalog(root_.string());
  ASSERT_OK(catalog.Summary("walks"));
  ASSERT_OK(WriteFileAtomically((root_ / "walks" / kDatasetSummaryFile).string(), "{not json"));
  DatasetCatalog restarted(root_.string());
  ASSERT_OK(restarted.Summary("walks"));
  EXPECT_EQ(restarted.loads(), 1);
  EXPECT_EQ(restarted.Summary("nothing").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(restarted.Summary("../walks").status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace dtfcn::server

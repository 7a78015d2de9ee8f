#include "model/io/dataset.h"

#include <filesystem>

#include "gtest/gtest.h"
#include "model/synth/synth.h"
#include "model/util/file_util.h"
#include "tests/unit/status_testing.h"
#include "tests/unit/test_dir.h"

namespace dtfcn {
namespace {

namespace fs = std::filesystem;

class DatasetTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::FreshTestDir("dataset_test");
    SynthOptions options;
    options.num_sequences = 3;
    options.min_frames = 100;
    options.max_frames = 200;
    ASSERT_OK(WriteSynthDataset(dir_.string(), options, "dataset_test"));
  }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  void Write(const std::string& name, const std::string& contents) {
    ASSERT_OK(WriteFileAtomically(Path(name), contents));
  }
  fs::path dir_;
};

TEST_F(DatasetTest, LoadsWhatSynthWrote) {
  auto dataset = LoadDataset(dir_.string());
  ASSERT_OK(dataset);
  EXPECT_EQ(dataset->sequences.size(), 3u);
  EXPECT_EQ(dataset->labels.size(), 10);
  EXPECT_DOUBLE_EQ(dataset->frame_rate, 60.0);
  for (const LabeledSequence& s : dataset->sequences) {
    EXPECT_EQ(static_cast<int64_t>(s.labels.size()), s.motion.num_frames);
    EXPECT_EQ(s.motion.num_joints(), 31);
  }
  EXPECT_EQ(dataset->fingerprint.size(), 64u);
}

TEST_F(DatasetTest, FingerprintFollowsContents) {
  auto before = LoadDataset(dir_.string());
  ASSERT_OK(before);
  EXPECT_EQ(LoadDataset(dir_.string())->fingerprint, before->fingerprint);
  std::string labels = *ReadFile(Path("seq_001.segments"));
  Write("seq_001.segments", labels + "# touched\n");
  auto after = LoadDataset(dir_.string());
  ASSERT_OK(after);
  EXPECT_NE(after->fingerprint, before->fingerprint);
}

// A dataset of CMU AMC takes: each reads with the skeleton beside it, which
// the fingerprint covers too.
TEST(AmcDatasetTest, TakesReadWithTheirSkeletonAndItCountsInTheFingerprint) {
  const fs::path dir = testing::FreshTestDir("amc_dataset");
  const std::string cmu = std::string(DTFCN_TEST_CMU_DIR) + "/amc/";
  fs::create_directories(dir / "takes");
  fs::copy_file(cmu + "13_11_forward_jump.amc", dir / "takes" / "13_11_forward_jump.amc");
  fs::copy_file(cmu + "13.asf", dir / "takes" / "13.asf");
  ASSERT_OK(WriteFileAtomically((dir / "takes" / "13_11.segments").string(), "0 415 jump\n"));
  ASSERT_OK(WriteFileAtomically((dir / "manifest.json").string(),
                                R"({"name": "amc", "frame_rate": 120, "label_names": ["jump"], "sequences": [)"
                                R"({"motion": "takes/13_11_forward_jump.amc", "labels": "takes/13_11.segments"}]})"));
  ASSERT_OK_AND_ASSIGN(const Dataset before, LoadDataset(dir.string()));
  ASSERT_EQ(before.sequences.size(), 1u);
  EXPECT_EQ(before.sequences[0].motion.num_frames, 415);
  EXPECT_EQ(before.sequences[0].motion.joint_names[1], "lhipjoint");
  std::string asf = *ReadFile((dir / "takes" / "13.asf").string());
  ASSERT_OK(WriteFileAtomically((dir / "takes" / "13.asf").string(), asf + "# touched\n"));
  ASSERT_OK_AND_ASSIGN(const Dataset after, LoadDataset(dir.string()));
  EXPECT_NE(after.fingerprint, before.fingerprint);
  fs::remove(dir / "takes" / "13.asf");
  const absl::Status lost = LoadDataset(dir.string()).status();
  EXPECT_NE(lost.message().find("no skeleton for the take"), std::string::npos) << lost;
}

TEST_F(DatasetTest, LabelFileOfWrongLengthNamesTheFile) {
  Write("seq_002.segments", "0 10 standing\n");
  auto dataset = LoadDataset(dir_.string());
  ASSERT_FALSE(dataset.ok());
  EXPECT_NE(dataset.status().message().find("seq_002.segments"), std::string::npos) << dataset.status();
  EXPECT_NE(dataset.status().message().find("cover frames [0, 10)"), std::string::npos) << dataset.status();
}

TEST_F(DatasetTest, UnknownLabelNamesFileAndLine) {
  std::string labels = *ReadFile(Path("seq_000.segments"));
  labels.replace(labels.find("standing"), 8, "sitting");
  Write("seq_000.segments", labels);
  auto dataset = LoadDataset(dir_.string());
  EXPECT_NE(dataset.status().message().find("seq_000.segments:2: unknown label 'sitting'"), std::string::npos)
      << dataset.status();
}

TEST_F(DatasetTest, CorruptRecordingNamesTheFile) {
  Write("seq_001.bvh", "HIERARCHY\nROOT Hips\n{\n");
  auto dataset = LoadDataset(dir_.string());
  EXPECT_NE(dataset.status().message().find("seq_001.bvh:4:1"), std::string::npos) << dataset.status();
}

TEST_F(DatasetTest, APositionBeyondAnyCaptureVolumeNamesTheFileFrameAndJoint) {
  std::string bvh = *ReadFile(Path("seq_001.bvh"));
  const size_t first_row = bvh.find('\n', bvh.find("Frame Time:")) + 1;
  bvh.replace(first_row, bvh.find(' ', first_row) - first_row, "1e30");  // the root's X position in frame 0
  Write("seq_001.bvh", bvh);
  auto dataset = LoadDataset(dir_.string());
  EXPECT_EQ(dataset.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(dataset.status().message().find("seq_001.bvh: position 1e+30 at frame 0, joint 'Hips', axis X is beyond"),
            std::string::npos)
      << dataset.status();
}

TEST_F(DatasetTest, ManifestProblems) {
  Write("manifest.json", "{\"label_names\": [\"a\"], \"frame_rate\": 60, \"sequences\": "
                         "[{\"motion\": \"../etc/passwd\", \"labels\": \"x.frames\"}]}");
  EXPECT_NE(LoadDataset(dir_.string()).status().message().find("leaves the dataset folder"), std::string::npos);
  Write("manifest.json", "{\"label_names\": [\"a\"], \"frame_rate\": 60, \"sequences\": "
                         "[{\"motion\": \"/etc/passwd\", \"labels\": \"x.frames\"}]}");
  EXPECT_NE(LoadDataset(dir_.string()).status().message().find("is absolute"), std::string::npos);
  Write("manifest.json", "{\"label_names\": [\"a\"], \"frame_rate\": 60, \"sequences\": []}");
  EXPECT_NE(LoadDataset(dir_.string()).status().message().find("lists no sequences"), std::string::npos);
  Write("manifest.json", "{\"label_names\": [\"a\"], \"frame_rate\": 60, \"colour\": 1}");
  EXPECT_NE(LoadDataset(dir_.string()).status().message().find("manifest.json"), std::string::npos);
  Write("manifest.json", "{\"label_names\": [\"standing\", \"left_step\", \"right_step\", \"begin_left_step\", "
                         "\"end_left_step\", \"begin_right_step\", \"end_right_step\", \"reach\", \"retrieve\", "
                         "\"turn\"], \"frame_rate\": 50, \"sequences\": "
                         "[{\"motion\": \"seq_000.bvh\", \"labels\": \"seq_000.segments\"}]}");
  {
    // A recording at another rate than the manifest's keeps its own; training resamples it.
    auto other_rate = LoadDataset(dir_.string());
    ASSERT_TRUE(other_rate.ok()) << other_rate.status();
    EXPECT_DOUBLE_EQ(other_rate->frame_rate, 50);
    EXPECT_DOUBLE_EQ(other_rate->sequences[0].motion.frame_rate, 60);
    EXPECT_EQ(static_cast<int64_t>(other_rate->sequences[0].labels.size()), other_rate->sequences[0].motion.num_frames);
  }
  Write("manifest.json", "{\"label_names\": [\"walk\", \"unknown\"], \"frame_rate\": 60, \"sequences\": "
                         "[{\"motion\": \"seq_000.bvh\", \"labels\": \"seq_000.segments\"}]}");
  const absl::Status reserved = LoadDataset(dir_.string()).status();
  EXPECT_EQ(reserved.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(reserved.message().find("manifest.json: label 'unknown' is reserved"), std::string::npos) << reserved;
  fs::remove(dir_ / "manifest.json");
  EXPECT_EQ(LoadDataset(dir_.string()).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(LoadDataset(Path("missing")).status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace dtfcn

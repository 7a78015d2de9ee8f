// The client's capture of several performers: one recording split by its
// subject prefixes, and the chunk layout `dtfcn stream` sends.
#include "client/cli/capture_take.h"

#include <cmath>
#include <limits>

#include "gtest/gtest.h"

namespace dtfcn::cli {
namespace {

// Two subjects' markers in one take, as Vicon names them; in frame 1 every
// marker of "bob" is lost.
Motion TwoSubjects() {
  Motion m;
  m.joint_names = {"ann:LKNE", "ann:RKNE", "bob:LKNE", "bob:RKNE"};
  m.frame_rate = 100;
  m.num_frames = 3;
  for (int64_t t = 0; t < 3; ++t) {
    for (int j = 0; j < 4; ++j) {
      for (int axis = 0; axis < 3; ++axis) {
        m.positions.push_back(t == 1 && j >= 2 ? std::numeric_limits<float>::quiet_NaN()
                                               : static_cast<float>(10 * t + j));
      }
    }
  }
  return m;
}

TEST(CaptureTakeTest, SplitsARecordingBySubjectPrefix) {
  std::vector<PerformerTake> performers = SplitBySubject(TwoSubjects(), "take");
  ASSERT_EQ(performers.size(), 2u);
  EXPECT_EQ(performers[0].name, "ann");
  EXPECT_EQ(performers[1].name, "bob");
  EXPECT_EQ(performers[1].motion.joint_names, (std::vector<std::string>{"LKNE", "RKNE"}));
  EXPECT_EQ(performers[1].motion.positions[0], 2.0f);
  EXPECT_EQ(performers[0].absent, (std::vector<char>{0, 0, 0}));
  EXPECT_EQ(performers[1].absent, (std::vector<char>{0, 1, 0})) << "every marker lost: absent";
  // One prefix (or none) is one performer, names untouched.
  Motion one = TwoSubjects();
  one.joint_names = {"ann:LKNE", "ann:RKNE", "ann:LANK", "ann:RANK"};
  std::vector<PerformerTake> whole = SplitBySubject(one, "take");
  ASSERT_EQ(whole.size(), 1u);
  EXPECT_EQ(whole[0].name, "take");
  EXPECT_EQ(whole[0].motion.joint_names[0], "ann:LKNE");
}

TEST(CaptureTakeTest, AChunkHoldsThePresentPerformersAndTheAbsentMarks) {
  CaptureTake take;
  take.frame_rate = 100;
  take.num_frames = 3;
  take.performers = SplitBySubject(TwoSubjects(), "take");
  v1::FrameChunk chunk;
  AppendCaptureFrames(take, 0, 3, &chunk);
  EXPECT_EQ(chunk.positions_size(), (2 + 1 + 2) * 2 * 3);
  ASSERT_EQ(chunk.absent_size(), 6);
  EXPECT_TRUE(chunk.absent(3));
  EXPECT_EQ(chunk.positions(12), 10.0f) << "frame 1 holds ann only";
  v1::FrameChunk first;
  AppendCaptureFrames(take, 0, 1, &first);
  EXPECT_EQ(first.absent_size(), 0) << "no mark when everyone is present";
  v1::StreamConfig config;
  AddPerformers(take, &config);
  ASSERT_EQ(config.performers_size(), 2);
  EXPECT_EQ(config.performers(1).name(), "bob");
  EXPECT_EQ(config.performers(1).joint_names(1), "RKNE");
}

}  // namespace
}  // namespace dtfcn::cli

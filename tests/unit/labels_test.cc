#include "model/io/labels.h"

#include <filesystem>

#include "gtest/gtest.h"
#include "model/util/file_util.h"
#include "tests/unit/status_testing.h"

namespace dtfcn {
namespace {

LabelSet Abc() { return *LabelSet::Create({"a", "b", "c"}); }

TEST(LabelSetTest, FindsNamesAndRefusesBadSets) {
  LabelSet set = Abc();
  EXPECT_EQ(set.size(), 3);
  EXPECT_EQ(set.Find("b"), 1);
  EXPECT_EQ(set.Find("zz"), -1);
  EXPECT_FALSE(LabelSet::Create({}).ok());
  EXPECT_FALSE(LabelSet::Create({"a", "a"}).ok());
  EXPECT_FALSE(LabelSet::Create({"a b"}).ok());
  EXPECT_FALSE(LabelSet::Create({""}).ok());
  EXPECT_EQ(PaperLabelNames().size(), 10u);
  EXPECT_OK(LabelSet::Create(PaperLabelNames()));
}

TEST(SegmentsTest, FramesToSegmentsAndBack) {
  const std::vector<int> frames = {0, 0, 1, 1, 1, 2, 0};
  const std::vector<LabeledSegment> segments = FramesToSegments(frames);
  EXPECT_EQ(segments, (std::vector<LabeledSegment>{{0, 2, 0}, {2, 5, 1}, {5, 6, 2}, {6, 7, 0}}));
  auto back = SegmentsToFrames(segments, 7, 3);
  ASSERT_OK(back);
  EXPECT_EQ(*back, frames);
  EXPECT_TRUE(FramesToSegments({}).empty());
}

TEST(SegmentsTest, ConfidenceIsTheMeanOverTheSegmentsFrames) {
  const std::vector<int> labels = {2, 2, 0, 0, 0, 1};
  const std::vector<float> confidence = {0.5f, 1.0f, 0.25f, 0.5f, 0.75f, 0.9f};
  const std::vector<ScoredSegment> whole = ScoredSegments(labels, confidence);
  ASSERT_EQ(whole.size(), 3u);
  EXPECT_EQ(whole[0].span, (LabeledSegment{0, 2, 2}));
  EXPECT_DOUBLE_EQ(whole[0].confidence, 0.75);
  EXPECT_EQ(whole[1].span, (LabeledSegment{2, 5, 0}));
  EXPECT_DOUBLE_EQ(whole[1].confidence, 0.5);
  EXPECT_EQ(whole[2].span, (LabeledSegment{5, 6, 1}));
  EXPECT_NEAR(whole[2].confidence, 0.9, 1e-7);
  // Frame by frame, as a stream makes them final: each run closes when the next opens.
  SegmentTracker tracker;
  std::vector<ScoredSegment> streamed;
  int opened = 0;
  for (size_t t = 0; t < labels.size(); ++t) {
    if (auto closed = tracker.Add(static_cast<int64_t>(t), labels[t], confidence[t])) streamed.push_back(*closed);
    opened += tracker.opened() ? 1 : 0;
  }
  EXPECT_EQ(streamed.size(), 2u) << "the last run is still open";
  if (auto last = tracker.Close(6)) streamed.push_back(*last);
  EXPECT_EQ(opened, 3);
  ASSERT_EQ(streamed.size(), whole.size());
  for (size_t i = 0; i < whole.size(); ++i) {
    EXPECT_EQ(streamed[i].span, whole[i].span);
    EXPECT_DOUBLE_EQ(streamed[i].confidence, whole[i].confidence);
  }
  EXPECT_FALSE(tracker.Close(6).has_value()) << "nothing is open after Close";
  EXPECT_TRUE(ScoredSegments({}, {}).empty());
}

TEST(SegmentsTest, MostLikelyLabelTakesTheFirstOfEqualMaxima) {
  EXPECT_EQ(MostLikelyLabel(std::vector<float>{0.1f, 0.7f, 0.2f}), 1);
  EXPECT_EQ(MostLikelyLabel(std::vector<float>{0.4f, 0.2f, 0.4f}), 0);
  EXPECT_EQ(MostLikelyLabel(std::vector<float>{1.0f}), 0);
}

TEST(SegmentsTest, SegmentsMustTileTheRecording) {
  EXPECT_NE(SegmentsToFrames(std::vector<LabeledSegment>{{0, 2, 0}, {3, 5, 1}}, 5, 3).status().message().find("gap"),
            std::string::npos);
  EXPECT_NE(SegmentsToFrames(std::vector<LabeledSegment>{{0, 3, 0}, {2, 5, 1}}, 5, 3).status().message().find("overlap"),
            std::string::npos);
  EXPECT_NE(SegmentsToFrames(std::vector<LabeledSegment>{{0, 3, 0}}, 5, 3).status().message().find("cover frames [0, 3)"),
            std::string::npos);
  EXPECT_FALSE(SegmentsToFrames(std::vector<LabeledSegment>{{0, 6, 0}}, 5, 3).ok());
  EXPECT_FALSE(SegmentsToFrames(std::vector<LabeledSegment>{{0, 5, 7}}, 5, 3).ok());
}

TEST(SegmentsTextTest, RoundTrip) {
  LabelSet set = Abc();
  const std::vector<LabeledSegment> segments = {{0, 4, 2}, {4, 9, 0}};
  const std::string text = FormatSegmentsText(segments, set);
  auto parsed = ParseSegmentsText(text, "x.segments", set);
  ASSERT_OK(parsed);
  EXPECT_EQ(*parsed, segments);
}

TEST(SegmentsTextTest, ErrorsNameFileAndLine) {
  LabelSet set = Abc();
  auto unknown = ParseSegmentsText("# comment\n0 4 a\n4 9 dance\n", "take.segments", set);
  EXPECT_EQ(unknown.status().message(), "take.segments:3: unknown label 'dance'");
  auto fields = ParseSegmentsText("0 4\n", "take.segments", set);
  EXPECT_NE(fields.status().message().find("take.segments:1: expected '<start> <end> <label>'"), std::string::npos);
  auto reversed = ParseSegmentsText("5 4 a\n", "take.segments", set);
  EXPECT_NE(reversed.status().message().find("end frame '4'"), std::string::npos);
  auto negative = ParseSegmentsText("-1 4 a\n", "take.segments", set);
  EXPECT_NE(negative.status().message().find("start frame '-1'"), std::string::npos);
}

TEST(FramesTextTest, RoundTripAndErrors) {
  LabelSet set = Abc();
  const std::vector<int> frames = {0, 1, 1, 2};
  auto parsed = ParseFramesText(FormatFramesText(frames, set), "x.frames", set);
  ASSERT_OK(parsed);
  EXPECT_EQ(*parsed, frames);
  EXPECT_EQ(ParseFramesText("a\r\nb\nq\n", "x.frames", set).status().message(), "x.frames:3: unknown label 'q'");
}

TEST(LabelFileTest, ReadsBothFormatsAndChecksLength) {
  const std::filesystem::path dir = std::filesystem::path(::testing::TempDir()) / "labels_test";
  std::filesystem::create_directories(dir);
  LabelSet set = Abc();
  ASSERT_OK(WriteFileAtomically((dir / "t.segments").string(), "0 2 a\n2 3 c\n"));
  ASSERT_OK(WriteFileAtomically((dir / "t.frames").string(), "a\na\nc\n"));
  ASSERT_OK(WriteFileAtomically((dir / "t.txt").string(), "a\n"));
  auto seg = ReadFrameLabelsFile((dir / "t.segments").string(), set, 3);
  ASSERT_OK(seg);
  auto fr = ReadFrameLabelsFile((dir / "t.frames").string(), set, 3);
  ASSERT_OK(fr);
  EXPECT_EQ(*seg, *fr);
  auto short_seg = ReadFrameLabelsFile((dir / "t.segments").string(), set, 4);
  EXPECT_NE(short_seg.status().message().find("t.segments: segments cover frames [0, 3) of a recording with 4"),
            std::string::npos)
      << short_seg.status();
  auto long_frames = ReadFrameLabelsFile((dir / "t.frames").string(), set, 2);
  EXPECT_NE(long_frames.status().message().find("has 3 frame labels for a recording of 2 frames"), std::string::npos);
  EXPECT_NE(ReadFrameLabelsFile((dir / "t.txt").string(), set, 1).status().message().find("unknown label file type"),
            std::string::npos);
  EXPECT_EQ(ReadFrameLabelsFile((dir / "none.frames").string(), set, 1).status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace dtfcn

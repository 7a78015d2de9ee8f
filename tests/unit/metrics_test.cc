#include "model/eval/metrics.h"

#include "gtest/gtest.h"

namespace dtfcn {
namespace {

using V = std::vector<int>;

TEST(MetricsTest, PerfectPrediction) {
  const V truth = {0, 0, 1, 1, 2};
  EXPECT_DOUBLE_EQ(FrameAccuracy(truth, truth), 100);
  EXPECT_DOUBLE_EQ(EditScore(truth, truth), 100);
  for (double tau : kOverlapThresholds) EXPECT_DOUBLE_EQ(OverlapMatches(truth, truth, tau).F1(), 100);
}

TEST(MetricsTest, ShiftedBoundary) {
  const V truth = {0, 0, 0, 0, 1, 1, 1, 1};
  const V pred = {0, 0, 0, 1, 1, 1, 1, 1};
  EXPECT_DOUBLE_EQ(FrameAccuracy(pred, truth), 87.5);
  EXPECT_DOUBLE_EQ(EditScore(pred, truth), 100);  // same order of runs
  // IoUs 3/4 and 4/5: both match even at tau = 0.5.
  const MatchCounts m = OverlapMatches(pred, truth, 0.5);
  EXPECT_EQ(m.tp, 2);
  EXPECT_EQ(m.fp, 0);
  EXPECT_EQ(m.fn, 0);
}

TEST(MetricsTest, OverSegmentation) {
  const V truth = {0, 0, 0, 0, 0, 0, 0, 0};
  const V pred = {0, 0, 0, 1, 1, 0, 0, 0};
  EXPECT_DOUBLE_EQ(FrameAccuracy(pred, truth), 75);
  // Runs A B A against A: Levenshtein 2 over 3 runs.
  EXPECT_NEAR(EditScore(pred, truth), 100.0 / 3, 1e-9);
  // At tau 0.1 the first A (IoU 3/8) matches; B and the second A are false positives.
  const MatchCounts low = OverlapMatches(pred, truth, 0.1);
  EXPECT_EQ(low.tp, 1);
  EXPECT_EQ(low.fp, 2);
  EXPECT_EQ(low.fn, 0);
  EXPECT_DOUBLE_EQ(low.F1(), 50);  // P = 1/3, R = 1
  const MatchCounts high = OverlapMatches(pred, truth, 0.5);
  EXPECT_EQ(high.tp, 0);
  EXPECT_EQ(high.fp, 3);
  EXPECT_EQ(high.fn, 1);
  EXPECT_DOUBLE_EQ(high.F1(), 0);
}

TEST(MetricsTest, EmptyAndSingleSegment) {
  EXPECT_DOUBLE_EQ(FrameAccuracy(V{}, V{}), 100);
  EXPECT_DOUBLE_EQ(EditScore(V{}, V{}), 100);
  EXPECT_DOUBLE_EQ(OverlapMatches(V{}, V{}, 0.1).F1(), 0);
  const V a = {2, 2, 2, 2};
  const V b = {1, 1, 1, 1};
  EXPECT_DOUBLE_EQ(FrameAccuracy(b, a), 0);
  EXPECT_DOUBLE_EQ(EditScore(b, a), 0);
  const MatchCounts m = OverlapMatches(b, a, 0.1);
  EXPECT_EQ(m.tp, 0);
  EXPECT_EQ(m.fp, 1);
  EXPECT_EQ(m.fn, 1);
}

TEST(MetricsTest, AccumulatorSumsCountsAndAveragesEdit) {
  MetricsAccumulator acc(3);
  acc.Add(V{0, 0, 0, 1, 1, 1, 1, 1}, V{0, 0, 0, 0, 1, 1, 1, 1});  // 7/8, edit 100, 2 tp
  acc.Add(V{0, 0, 0, 1, 1, 0, 0, 0}, V{0, 0, 0, 0, 0, 0, 0, 0});  // 6/8, edit 33.3
  const SplitMetrics s = acc.Summary();
  EXPECT_EQ(s.frames, 16);
  EXPECT_EQ(s.sequences, 2);
  EXPECT_DOUBLE_EQ(s.frame_accuracy, 100.0 * 13 / 16);
  EXPECT_NEAR(s.edit, (100 + 100.0 / 3) / 2, 1e-9);
  // tau 0.1: tp 2 + 1, fp 0 + 2, fn 0 + 0 -> P = 3/5, R = 1, F1 = 75.
  EXPECT_NEAR(s.f1[0], 75, 1e-9);
  EXPECT_EQ(acc.confusion()[0][1], 3);
  EXPECT_EQ(acc.confusion()[1][1], 4);
  const std::vector<ClassScores> per_class = acc.PerClass();
  EXPECT_EQ(per_class[0].support, 12);
  EXPECT_NEAR(per_class[0].recall, 100.0 * 9 / 12, 1e-9);
  EXPECT_NEAR(per_class[1].precision, 100.0 * 4 / 7, 1e-9);
  EXPECT_EQ(per_class[2].support, 0);
  EXPECT_NE(FormatConfusion(acc, {"a", "b", "c"}).find("truth"), std::string::npos);
}

}  // namespace
}  // namespace dtfcn

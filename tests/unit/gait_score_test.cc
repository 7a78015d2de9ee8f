#include "model/eval/gait_score.h"

#include <cmath>
#include <filesystem>
#include <iostream>

#include "absl/strings/str_format.h"
#include "gtest/gtest.h"
#include "model/encode/body.h"
#include "model/eval/zeni.h"
#include "model/io/c3d.h"
#include "model/io/kinematics.h"
#include "model/io/motion_file.h"
#include "model/synth/synth.h"
#include "tests/unit/status_testing.h"

namespace dtfcn {
namespace {

FootEvents LeftStrikes(std::vector<double> times) {
  FootEvents e;
  e.strikes[0] = std::move(times);
  return e;
}

TEST(GaitScore, MatchesOneToOneWithinEachToleranceAndCountsPrecisionInsideTheLabelledSpan) {
  // 3.0 s lies outside the span the lab labelled (1.0 .. 2.0 s, widened by 50 ms).
  const GaitScore s = ScoreGait(LeftStrikes({1.0, 2.0}), LeftStrikes({1.010, 2.040, 3.0}));
  EXPECT_EQ(s.strikes.truth, 2);
  EXPECT_EQ(s.strikes.predicted, 2);
  EXPECT_DOUBLE_EQ(s.strikes.Recall(0), 0.5);  // only 10 ms is within 16 ms
  EXPECT_DOUBLE_EQ(s.strikes.Recall(1), 1.0);
  EXPECT_DOUBLE_EQ(s.strikes.Precision(1), 1.0);
  EXPECT_NEAR(s.strikes.MedianAbsError(), 0.025, 1e-12);
  EXPECT_NEAR(s.strikes.Bias(), 0.025, 1e-12);
  EXPECT_EQ(s.offs.truth, 0);
  EXPECT_TRUE(std::isnan(s.offs.Recall(1)));
}

TEST(GaitScore, OnePredictionMatchesOneTrueEventTheNearest) {
  const GaitScore s = ScoreGait(LeftStrikes({1.0, 1.03}), LeftStrikes({1.01}));
  EXPECT_EQ(s.strikes.matched[1], 1);
  ASSERT_EQ(s.strikes.errors_s.size(), 1u);
  EXPECT_NEAR(s.strikes.errors_s[0], 0.01, 1e-12);
}

TEST(GaitScore, FeetAreNotMixed) {
  FootEvents right;
  right.strikes[1] = {1.0};
  const GaitScore s = ScoreGait(LeftStrikes({1.0}), right);
  EXPECT_EQ(s.strikes.matched[1], 0);
  EXPECT_DOUBLE_EQ(s.strikes.Precision(1), 0.0);
}

TEST(GaitScore, StrikesEndEachStepOfThatFootButNotTheTakeOrAStretchWithoutData) {
  const std::vector<std::string> names = {"standing", "left_step", "right_step", "begin_left_step"};
  // At 10 Hz from 1.0 s: a begin step of the left foot, a right step, a left step to the end.
  const FootEvents e = StrikesFromLabels({0, 0, 3, 3, 3, 2, 2, 2, 1, 1}, names, 1.0, 10.0);
  EXPECT_EQ(e.strikes[0], std::vector<double>({1.5}));
  EXPECT_EQ(e.strikes[1], std::vector<double>({1.8}));
  EXPECT_TRUE(e.offs[0].empty() && e.offs[1].empty());
  const FootEvents cut = StrikesFromLabels({1, 1, -1, -1, 2}, names, 0.0, 10.0);
  EXPECT_TRUE(cut.strikes[0].empty() && cut.strikes[1].empty());
}

// Every real trial with foot events, on the canonical body.
std::vector<std::string> RealTrials() {
  std::vector<std::string> out = {std::string(DTFCN_TEST_C3D_DIR) + "/Qualisys.c3d"};
  for (const auto& entry : std::filesystem::recursive_directory_iterator(DTFCN_TEST_GAIT_DIR)) {
    if (entry.path().extension() == ".c3d") out.push_back(entry.path().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

TEST(Zeni, FindsTheLabsFootEventsOnRealTrials) {
  GaitScore pooled;
  for (const std::string& path : RealTrials()) {
    auto file = ReadC3dFile(path);
    ASSERT_OK(file);
    const FootEvents truth = FootEventsOf(file->events);
    if (truth.size() == 0) continue;
    auto motion = ReadMotionFile(path);
    ASSERT_OK(motion);
    auto canonical = OnCanonicalBodyWithHeels(*motion);
    ASSERT_OK(canonical);
    const GaitScore s = ScoreGait(truth, ZeniEvents(*canonical, (file->first_frame - 1) / file->point_rate));
    std::cout << absl::StreamFormat("%-45s strikes %2d: recall %.2f/%.2f precision %.2f median %.0f ms bias %+.0f ms; "
                                    "offs %2d: recall %.2f/%.2f\n",
                                    std::filesystem::path(path).filename().string(), s.strikes.truth,
                                    s.strikes.Recall(0), s.strikes.Recall(1), s.strikes.Precision(1),
                                    1000 * s.strikes.MedianAbsError(), 1000 * s.strikes.Bias(), s.offs.truth,
                                    s.offs.Recall(0), s.offs.Recall(1));
    pooled.Add(s);
  }
  std::cout << absl::StreamFormat("pooled strikes %d: recall %.3f/%.3f precision %.3f median %.1f ms bias %+.1f ms; "
                                  "offs %d: recall %.3f/%.3f precision %.3f median %.1f ms bias %+.1f ms\n",
                                  pooled.strikes.truth, pooled.strikes.Recall(0), pooled.strikes.Recall(1),
                                  pooled.strikes.Precision(1), 1000 * pooled.strikes.MedianAbsError(),
                                  1000 * pooled.strikes.Bias(), pooled.offs.truth, pooled.offs.Recall(0),
                                  pooled.offs.Recall(1), pooled.offs.Precision(1), 1000 * pooled.offs.MedianAbsError(),
                                  1000 * pooled.offs.Bias());
  EXPECT_GE(pooled.strikes.truth, 70);
  // Foot-offs nearly all within 50 ms, strikes mostly, about 30 ms early
  // (docs/results/README.md). A guard against regressions of the reader, the
  // maps or the rule, below what it reaches.
  EXPECT_GE(pooled.strikes.Recall(1), 0.65);
  EXPECT_GE(pooled.offs.Recall(1), 0.90);
  EXPECT_LE(pooled.offs.MedianAbsError(), 0.016);
}

}  // namespace
}  // namespace dtfcn

#include "model/eval/gait_score.h"

#include <array>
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

// Rows of [T, 3] probabilities over {standing, left_step, right_step}.
std::vector<float> Rows(const std::vector<std::array<float, 3>>& rows) {
  std::vector<float> out;
  for (const auto& r : rows) out.insert(out.end(), r.begin(), r.end());
  return out;
}

TEST(GaitScore, StrikesFromProbabilitiesFallWhereTheStepGivesWayFinerThanAFrame) {
  const std::vector<std::string> names = {"standing", "left_step", "right_step"};
  // At 10 Hz from 1.0 s: the left step's margin over the right step goes
  // +0.6 (frame 2) to -0.2 (frame 3): it crosses 3/4 of the way, at 1.275 s;
  // plus half a frame of the 100 Hz recording, 1.280 s.
  const FootEvents e = StrikesFromProbabilities(Rows({{0, 1, 0}, {0, 0.9f, 0.1f}, {0, 0.8f, 0.2f}, {0, 0.4f, 0.6f},
                                                      {0, 0.1f, 0.9f}, {0, 0, 1}, {1, 0, 0}}),
                                                {}, names, 1.0, 10.0, 100.0);
  ASSERT_EQ(e.strikes[0].size(), 1u);
  EXPECT_NEAR(e.strikes[0][0], 1.280, 1e-6);
  // The right step gives way to standing between frames 5 and 6 with no
  // crossing to interpolate (1.0 against 0.0, then 0.0 against 1.0): half-way.
  ASSERT_EQ(e.strikes[1].size(), 1u);
  EXPECT_NEAR(e.strikes[1][0], 1.0 + 5.5 / 10.0 + 0.005, 1e-6);
}

TEST(GaitScore, StrikesFromProbabilitiesNeedAnotherLabelAfterTheStepAndData) {
  const std::vector<std::string> names = {"standing", "left_step", "right_step", "end_left_step"};
  const std::array<float, 4> left = {0, 1, 0, 0}, right = {0, 0, 1, 0}, end_left = {0, 0, 0, 1};
  // At 100 Hz: left 30 frames, its last step 20, then the right foot's 40.
  std::vector<float> p;
  for (int t = 0; t < 90; ++t) {
    const auto& row = t < 30 ? left : t < 50 ? end_left : right;
    p.insert(p.end(), row.begin(), row.end());
  }
  const FootEvents e = StrikesFromProbabilities(p, {}, names, 0.0, 100.0, 100.0);
  ASSERT_EQ(e.strikes[0].size(), 1u) << "left_step to end_left_step is the same foot's step";
  EXPECT_NEAR(e.strikes[0][0], 0.50, 1e-6);  // 49.5 frames, plus half a 100 Hz frame
  EXPECT_TRUE(e.strikes[1].empty()) << "no strike at the end of the take";
  std::vector<char> no_data(90, 0);
  for (size_t t = 50; t < no_data.size(); ++t) no_data[t] = 1;
  const FootEvents cut = StrikesFromProbabilities(p, no_data, names, 0.0, 100.0, 100.0);
  EXPECT_TRUE(cut.strikes[0].empty() && cut.strikes[1].empty()) << "no strike into frames without data";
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

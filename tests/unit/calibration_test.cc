#include "model/eval/calibration.h"

#include <cmath>
#include <vector>

#include "gtest/gtest.h"

namespace dtfcn {
namespace {

int GridIndex(double temperature) {
  const std::vector<double>& grid = CalibrationTemperatures();
  for (size_t i = 0; i < grid.size(); ++i) {
    if (std::abs(grid[i] - temperature) < 1e-12) return static_cast<int>(i);
  }
  return -1;
}

// `n` frames of three labels with logits (z, 0, 0), of which `right` are labelled 0 (the top label).
v1::CalibrationStats Frames(float z, int n, int right) {
  v1::CalibrationStats stats = NewCalibrationStats();
  const float logits[3] = {z, 0, 0};
  for (int i = 0; i < n; ++i) AddCalibrationFrame(logits, i < right ? 0 : 1, &stats);
  return stats;
}

TEST(CalibrationTest, GridHoldsOneAndSpansAQuarterToEight) {
  const std::vector<double>& grid = CalibrationTemperatures();
  EXPECT_DOUBLE_EQ(grid.front(), 0.25);
  EXPECT_DOUBLE_EQ(grid.back(), 8);
  EXPECT_GE(GridIndex(1.0), 0);
}

TEST(CalibrationTest, AFrameAddsItsNllAndItsBinAtEveryTemperature) {
  const v1::CalibrationStats stats = Frames(2, 1, 1);
  for (const double t : {1.0, 2.0, 0.5}) {
    const int i = GridIndex(t);
    ASSERT_GE(i, 0);
    const double top = std::exp(2 / t) / (std::exp(2 / t) + 2);  // softmax of (2, 0, 0) / t
    EXPECT_NEAR(stats.nll(i), -std::log(top), 1e-12) << t;
    const int bin = static_cast<int>(top * kCalibrationBins);
    EXPECT_EQ(stats.bin_frames(i * kCalibrationBins + bin), 1) << t;
    EXPECT_NEAR(stats.bin_confidence(i * kCalibrationBins + bin), top, 1e-12) << t;
    EXPECT_EQ(stats.bin_correct(i * kCalibrationBins + bin), 1) << t;
    // Right once with confidence `top`: the error is 1 - top.
    EXPECT_NEAR(ExpectedCalibrationError(stats, i), 100 * (1 - top), 1e-9) << t;
  }
  EXPECT_EQ(stats.frames(), 1);
}

TEST(CalibrationTest, AnOverconfidentModelGetsAHotterTemperatureAndLessError) {
  // Top probability 0.9993 at T = 1, right 60 % of the time.
  const v1::Calibration fit = FitTemperature(Frames(8, 100, 60));
  EXPECT_GT(fit.temperature(), 1);
  EXPECT_LT(fit.nll_after(), fit.nll_before());
  EXPECT_NEAR(fit.ece_before(), 100 * (std::exp(8.0) / (std::exp(8.0) + 2) - 0.6), 1e-6);
  EXPECT_LT(fit.ece_after(), fit.ece_before() / 4);
  EXPECT_EQ(fit.frames(), 100);
  EXPECT_EQ(fit.bins(), kCalibrationBins);
}

TEST(CalibrationTest, AnUnderconfidentModelGetsAColderTemperature) {
  const v1::Calibration fit = FitTemperature(Frames(0.5f, 50, 50));  // always right, top probability 0.45
  EXPECT_LT(fit.temperature(), 1);
  EXPECT_LT(fit.ece_after(), fit.ece_before());
}

TEST(CalibrationTest, FoldsAddUpToThePooledFrames) {
  v1::CalibrationStats pooled;
  ASSERT_TRUE(AddCalibrationStats(Frames(8, 40, 40), &pooled).ok());
  ASSERT_TRUE(AddCalibrationStats(Frames(8, 60, 20), &pooled).ok());
  const v1::CalibrationStats whole = Frames(8, 100, 60);
  EXPECT_EQ(pooled.frames(), 100);
  for (int i = 0; i < whole.nll_size(); ++i) EXPECT_NEAR(pooled.nll(i), whole.nll(i), 1e-9);
  EXPECT_EQ(FitTemperature(pooled).temperature(), FitTemperature(whole).temperature());
  v1::CalibrationStats other = Frames(8, 1, 1);
  other.mutable_temperatures()->Set(0, 0.3);
  EXPECT_FALSE(AddCalibrationStats(other, &pooled).ok());
}

TEST(CalibrationTest, NoFramesMeansNoTemperatureAndTheServerUsesOne) {
  EXPECT_EQ(FitTemperature(NewCalibrationStats()).temperature(), 0);
  v1::ModelCard card;
  EXPECT_EQ(SoftmaxTemperature(card), 1);
  card.mutable_cross_validation()->mutable_calibration()->set_temperature(1.5);
  EXPECT_EQ(SoftmaxTemperature(card), 1.5);
}

}  // namespace
}  // namespace dtfcn

#include "model/eval/novelty.h"

#include <cmath>
#include <numeric>
#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "model/util/random.h"
#include "tests/unit/status_testing.h"

namespace dtfcn {
namespace {

// Two classes in 3 channels around (0,0,0) and (10,0,0), standard deviations
// 2, 1, 0.5 per channel: the fitted score of a point is its squared
// distance to the nearer mean in units of those deviations.
TEST(NoveltyTest, MahalanobisOfAFittedGaussianIsTheWhitenedDistanceToTheNearestMean) {
  GaussianFit fit(3);  // class 2 never seen: no mean of its own
  Rng rng(5);
  const double sd[3] = {2, 1, 0.5};
  for (int i = 0; i < 40000; ++i) {
    const int label = i % 2;
    float h[3];
    for (int c = 0; c < 3; ++c) h[c] = static_cast<float>((c == 0 ? 10.0 * label : 0.0) + sd[c] * rng.Normal());
    fit.Add(h, label);
  }
  auto model_or = fit.Fit();
  ASSERT_OK(model_or);
  const v1::NoveltyModel& model = *model_or;
  EXPECT_EQ(model.hidden_channels(), 3);
  EXPECT_EQ(model.frames(), 40000);
  ASSERT_EQ(model.classes_size(), 2);
  auto scorer_or = MahalanobisScorer::Create(model, 3);
  ASSERT_OK(scorer_or);
  const MahalanobisScorer& scorer = *scorer_or;
  float scratch[3];
  const float at_mean[3] = {10, 0, 0}, along_x[3] = {4, 0, 0}, along_z[3] = {0, 0, 1.5f}, between[3] = {5, 0, 0};
  EXPECT_NEAR(scorer.Score(at_mean, scratch), 0, 0.05);
  EXPECT_NEAR(scorer.Score(along_x, scratch), 4.0, 0.15);   // (4 / 2)^2
  EXPECT_NEAR(scorer.Score(along_z, scratch), 9.0, 0.4);    // (1.5 / 0.5)^2
  EXPECT_NEAR(scorer.Score(between, scratch), 6.25, 0.25);  // (5 / 2)^2 from either mean
  EXPECT_FALSE(MahalanobisScorer::Create(model, 4).ok());
  EXPECT_FALSE(GaussianFit(2).Fit().ok());
}

TEST(NoveltyTest, AChannelThatNeverFiresStillFits) {
  GaussianFit fit(1);
  Rng rng(2);
  for (int i = 0; i < 100; ++i) {
    const float h[2] = {static_cast<float>(rng.Normal()), 0.0f};
    fit.Add(h, 0);
  }
  auto model_or = fit.Fit();
  ASSERT_OK(model_or);
  const v1::NoveltyModel& model = *model_or;
  auto scorer_or = MahalanobisScorer::Create(model, 2);
  ASSERT_OK(scorer_or);
  const MahalanobisScorer& scorer = *scorer_or;
  float scratch[2];
  const float quiet[2] = {0, 0}, firing[2] = {0, 1};
  EXPECT_LT(scorer.Score(quiet, scratch), 1);
  EXPECT_GT(scorer.Score(firing, scratch), 100) << "a dead channel firing is very unlike the training data";
}

TEST(NoveltyTest, LogitAndInputScores) {
  const float even[2] = {0, 0};
  EXPECT_NEAR(EnergyScore(even, 1.0), -std::log(2.0), 1e-6);
  EXPECT_NEAR(EnergyScore(even, 2.0), -2 * std::log(2.0), 1e-6);
  EXPECT_NEAR(MaxSoftmaxScore(even, 1.0), 0.5, 1e-6);
  const float confident[3] = {20, 0, 0};
  EXPECT_LT(MaxSoftmaxScore(confident, 1.0), 1e-6);
  EXPECT_LT(EnergyScore(confident, 1.0), EnergyScore(even, 1.0)) << "confident logits score as less novel";
  const float column[4] = {-0.5f, 0.5f, 1.25f, 1.0f};
  EXPECT_FLOAT_EQ(InputRangeScore(column), 0.75f);
}

TEST(NoveltyTest, AurocAndFalsePositivesAtATruePositiveRate) {
  std::vector<float> known(100), novel(100);
  std::iota(known.begin(), known.end(), 0.0f);
  std::iota(novel.begin(), novel.end(), 50.0f);
  // Novel beats known in every pair but those among the 50 shared values (half of them ties).
  EXPECT_NEAR(Auroc(known, novel), 1.0 - (50.0 * 50 / 2) / (100.0 * 100), 1e-9);
  EXPECT_DOUBLE_EQ(Auroc(known, known), 0.5);
  std::vector<float> high(100);
  std::iota(high.begin(), high.end(), 1000.0f);
  EXPECT_DOUBLE_EQ(Auroc(known, high), 1.0);
  EXPECT_DOUBLE_EQ(Auroc(high, known), 0.0);
  // Flagging 95 % of the novel frames takes a threshold of 55: known 55..99 pass it.
  EXPECT_DOUBLE_EQ(FalsePositiveRateAt(known, novel, 0.95), 0.45);
  EXPECT_DOUBLE_EQ(FalsePositiveRateAt(known, high, 0.95), 0.0);
}

TEST(NoveltyTest, ThresholdPoolsTheFoldsByTheirFrames) {
  // Fold A: 0..999; fold B: 1000..2999 (twice the frames). Pooled, 95 % of
  // the 3000 frames lie at or below ~2850.
  std::vector<std::vector<float>> a(kNumNoveltyScores), b(kNumNoveltyScores);
  for (int i = 0; i < 1000; ++i) {
    for (auto& s : a) s.push_back(static_cast<float>(i));
  }
  for (int i = 1000; i < 3000; ++i) {
    for (auto& s : b) s.push_back(static_cast<float>(i));
  }
  const v1::NoveltyStats sa = SummarizeNoveltyScores(a), sb = SummarizeNoveltyScores(b);
  EXPECT_EQ(sa.frames(), 1000);
  EXPECT_EQ(sa.scores_size(), kNumNoveltyScores);
  EXPECT_FLOAT_EQ(sa.quantiles(0), 0);
  EXPECT_FLOAT_EQ(sa.quantiles(sa.quantiles_per_score() - 1), 999);
  const v1::NoveltyStats* folds[] = {&sa, &sb};
  auto t_or = FitNoveltyThresholds(folds, 0.95);
  ASSERT_OK(t_or);
  const v1::NoveltyThresholds& t = *t_or;
  EXPECT_EQ(t.frames(), 3000);
  EXPECT_EQ(t.served_score(), kServedNoveltyScore);
  ASSERT_EQ(t.thresholds_size(), kNumNoveltyScores);
  EXPECT_NEAR(t.thresholds(0), 2850, 5);
  float served = 0;
  ASSERT_TRUE(ServedThreshold(t, &served));
  EXPECT_EQ(served, t.thresholds(kMahalanobisScore));
  v1::NoveltyStats other = sb;
  other.set_quantiles_per_score(11);
  const v1::NoveltyStats* mixed[] = {&sa, &other};
  EXPECT_FALSE(FitNoveltyThresholds(mixed, 0.95).ok());
}

// Two takes of served scores: 100 zeros then a run of 20 tens; then 2 tens
// and 78 zeros. With 3-frame runs, 18 of the first run's frames are
// unknown, and none of the second take's: its 2 tens start a new run.
TEST(NoveltyTest, HeldOutUnknownFractionFollowsTheRunRuleTakeByTake) {
  std::vector<float> served(100, 0.0f);
  served.insert(served.end(), 20, 10.0f);
  served.insert(served.end(), 2, 10.0f);
  served.insert(served.end(), 78, 0.0f);
  const std::vector<std::vector<float>> scores(kNumNoveltyScores, served);
  v1::NoveltyStats stats = SummarizeNoveltyScores(scores);
  const int q = stats.quantiles_per_score();
  const size_t two_takes[] = {120, 200};
  AddServedUnknownFractions(scores, two_takes, 3, &stats);
  ASSERT_EQ(stats.served_unknown_fraction_size(), q);
  EXPECT_FLOAT_EQ(stats.served_unknown_fraction(0), 18.0f / 200) << "threshold 0: the tens above it, in runs of 3";
  EXPECT_FLOAT_EQ(stats.served_unknown_fraction(q - 1), 0) << "nothing is above the largest score";
  const size_t one_take[] = {200};
  AddServedUnknownFractions(scores, one_take, 3, &stats);
  EXPECT_FLOAT_EQ(stats.served_unknown_fraction(0), 20.0f / 200) << "as one take the second take's tens join the run";
  AddServedUnknownFractions(scores, two_takes, 1, &stats);
  EXPECT_FLOAT_EQ(stats.served_unknown_fraction(0), 22.0f / 200) << "runs of one frame flag every ten";
  // 178 zeros and 22 tens: the 95 % quantile lies among the tens.
  EXPECT_FLOAT_EQ(ServedTrainQuantile(scores), 10.0f);
  EXPECT_FLOAT_EQ(ScoreQuantile({0, 1, 2, 3, 4}, 0.5), 2.0f);
  EXPECT_FLOAT_EQ(ScoreQuantile({4, 0}, 0.25), 1.0f) << "unsorted input, linear between values";
}

// Fold statistics made by hand: three quantiles 0, 1, 2 of every score, so
// the pooled threshold at 75 % known is 1.5; each fold's unknown fraction is
// read between its quantiles there and the folds pooled by their frames.
TEST(NoveltyTest, HeldOutUnknownFractionAtTheServedThreshold) {
  auto fold = [](int64_t frames, std::vector<float> unknown) {
    v1::NoveltyStats s;
    s.set_quantiles_per_score(3);
    s.set_frames(frames);
    for (const std::string& name : NoveltyScoreNames()) {
      s.add_scores(name);
      for (float v : {0.0f, 1.0f, 2.0f}) s.add_quantiles(v);
    }
    for (float u : unknown) s.add_served_unknown_fraction(u);
    return s;
  };
  const v1::NoveltyStats a = fold(100, {0.5f, 0.1f, 0}), b = fold(300, {0.2f, 0.04f, 0});
  const v1::NoveltyStats* folds[] = {&a, &b};
  auto t_or = FitNoveltyThresholds(folds, 0.75);
  ASSERT_OK(t_or);
  EXPECT_NEAR(t_or->thresholds(kMahalanobisScore), 1.5, 1e-4);
  ASSERT_TRUE(t_or->has_unknown_fraction());
  EXPECT_NEAR(t_or->unknown_fraction(), (100 * 0.05 + 300 * 0.02) / 400, 1e-5);
  EXPECT_EQ(t_or->served_scale(), 0) << "no fold knows its training quantile: the pooled threshold is served";
  const v1::NoveltyStats older = fold(300, {});
  const v1::NoveltyStats* mixed[] = {&a, &older};
  t_or = FitNoveltyThresholds(mixed, 0.75);
  ASSERT_OK(t_or);
  EXPECT_FALSE(t_or->has_unknown_fraction()) << "a fold scored without the run rule leaves it unset";

  // With each fold's training quantile (0.5 and 1.0): the scale is the
  // threshold over their frames-weighted mean, and each fold's unknown
  // fraction is read at the threshold its own model serves.
  v1::NoveltyStats a2 = a, b2 = b;
  a2.set_served_train_quantile(0.5f);
  b2.set_served_train_quantile(1.0f);
  const v1::NoveltyStats* scaled_folds[] = {&a2, &b2};
  t_or = FitNoveltyThresholds(scaled_folds, 0.75);
  ASSERT_OK(t_or);
  const double scale = 1.5 / ((100 * 0.5 + 300 * 1.0) / 400);
  EXPECT_NEAR(t_or->served_scale(), scale, 1e-4);
  const double at_a = 0.5 * scale, at_b = 1.0 * scale;  // both between the quantiles 0 and 1, 1 and 2
  const double unknown_a = 0.5 + at_a * (0.1 - 0.5), unknown_b = 0.04 + (at_b - 1) * (0 - 0.04);
  EXPECT_NEAR(t_or->unknown_fraction(), (100 * unknown_a + 300 * unknown_b) / 400, 1e-5);
  EXPECT_FLOAT_EQ(ScaledThreshold(*t_or, 1.5f, 2.0f), static_cast<float>(2 * scale));
  EXPECT_FLOAT_EQ(ScaledThreshold(*t_or, 1.5f, 0.0f), 1.5f) << "a model without a training quantile";
}

// A card's served threshold: the scale times the model's own training
// quantile; the pooled one for a card from before the scale.
TEST(NoveltyTest, ServedThresholdIsScaledToTheModel) {
  GaussianFit fit(2);
  Rng rng(3);
  for (int i = 0; i < 200; ++i) {
    const float h[2] = {static_cast<float>(rng.Normal()), static_cast<float>(rng.Normal() + 5 * (i % 2))};
    fit.Add(h, i % 2);
  }
  v1::ModelCard card;
  card.set_frame_rate(60);
  *card.mutable_novelty() = *fit.Fit();
  v1::NoveltyThresholds* t = card.mutable_cross_validation()->mutable_novelty();
  t->set_served_score(kServedNoveltyScore);
  for (const std::string& name : NoveltyScoreNames()) {
    t->add_scores(name);
    t->add_thresholds(name == kServedNoveltyScore ? 4.0f : 100.0f);
  }
  auto served_or = ServedNoveltyOf(card);
  ASSERT_OK(served_or);
  ASSERT_TRUE(served_or->has_value());
  EXPECT_EQ((*served_or)->threshold, 4.0f) << "no scale: the pooled threshold";
  EXPECT_EQ((*served_or)->min_frames, 30) << "0.5 s at 60 Hz";
  t->set_served_scale(2.5);
  card.mutable_novelty()->set_train_quantile(3.0f);
  served_or = ServedNoveltyOf(card);
  ASSERT_OK(served_or);
  EXPECT_FLOAT_EQ((*served_or)->threshold, 7.5f);
  EXPECT_EQ((*served_or)->pooled_threshold, 4.0f);
  card.clear_novelty();
  served_or = ServedNoveltyOf(card);
  ASSERT_OK(served_or);
  EXPECT_FALSE(served_or->has_value()) << "no novelty model: nothing is flagged";
}

TEST(NoveltyTest, TrailingMeanLooksOnlyBack) {
  std::vector<float> v = {3, 0, 6, 0, 0};
  TrailingMean(2, &v);
  EXPECT_EQ(v, (std::vector<float>{3, 1.5f, 3, 3, 0}));
  std::vector<float> same = {1, 2};
  TrailingMean(1, &same);
  EXPECT_EQ(same, (std::vector<float>{1, 2}));
}

TEST(NoveltyTest, UnknownAfterARunOfFramesAboveTheThreshold) {
  const float scores[] = {0, 0, 5, 5, 5, 5, 0, 5, 5, 0};
  UnknownRun run(1.0f, 3);
  std::vector<int> unknown;
  for (float s : scores) unknown.push_back(run.Next(s));
  EXPECT_EQ(unknown, (std::vector<int>{0, 0, 0, 0, 1, 1, 0, 0, 0, 0}));
  UnknownRun single(1.0f, 1);
  EXPECT_TRUE(single.Next(1.5f));
  EXPECT_FALSE(single.Next(1.0f)) << "at the threshold passes as known";
}

}  // namespace
}  // namespace dtfcn

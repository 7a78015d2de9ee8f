#include "model/eval/hybrid_strikes.h"

#include <vector>

#include "gtest/gtest.h"

namespace dtfcn {
namespace {

FootEvents Strikes(std::vector<double> left, std::vector<double> right = {}) {
  FootEvents e;
  e.strikes = {std::move(left), std::move(right)};
  return e;
}

// A take from 0 to 5 s: strikes before 0.15 s or after 4.85 s are near an end.
constexpr double kFirst = 0.0, kLast = 5.0;

TEST(HybridStrikes, TheOffsetIsTheMedianOfModelMinusRuleAwayFromTheEnds) {
  // Interior pairs differ by +30, +40 and +50 ms (median 40); the pair at
  // 0.10 s lies near the start and the one 0.2 s apart is no pair.
  const FootEvents model = Strikes({0.10, 1.03, 2.04}, {1.55, 3.20});
  const FootEvents rule = Strikes({0.0, 1.0, 2.0}, {1.50, 3.0});
  EXPECT_NEAR(RuleToModelOffset(model, rule, kFirst, kLast), 0.040, 1e-12);
  // An even count: the mean of the middle two.
  EXPECT_NEAR(RuleToModelOffset(Strikes({1.03, 2.04}), Strikes({1.0, 2.0}), kFirst, kLast), 0.035, 1e-12);
  // Without pairs the rule keeps its own timing.
  EXPECT_EQ(RuleToModelOffset(Strikes({1.0}), Strikes({2.0}), kFirst, kLast), 0.0);
}

TEST(HybridStrikes, TheRulesStrikesNearTheEndsReplaceTheModelsOfTheSameStep) {
  // Offset +40 ms from the two interior pairs. Near the start the model puts
  // the left strike 0.07 s late (at 0.12; the rule, shifted, at 0.05); near
  // the end the rule finds a right strike the model has not.
  const FootEvents model = Strikes({0.12, 1.04, 2.04}, {1.54});
  const FootEvents rule = Strikes({0.01, 1.0, 2.0}, {1.50, 4.90});
  const FootEvents hybrid = HybridStrikes(model, rule, kFirst, kLast);
  ASSERT_EQ(hybrid.strikes[0].size(), 3u);
  EXPECT_NEAR(hybrid.strikes[0][0], 0.05, 1e-12);
  EXPECT_DOUBLE_EQ(hybrid.strikes[0][1], 1.04);  // the interior stays the model's
  EXPECT_DOUBLE_EQ(hybrid.strikes[0][2], 2.04);
  ASSERT_EQ(hybrid.strikes[1].size(), 2u);
  EXPECT_DOUBLE_EQ(hybrid.strikes[1][0], 1.54);
  EXPECT_NEAR(hybrid.strikes[1][1], 4.94, 1e-12);
}

TEST(HybridStrikes, AModelStrikeNearAnEndStaysWhereTheRuleHasNone) {
  // The rule has no strike near the end (its 4.5 s lies inside), so the
  // model's strike at 4.9 s stays; so does its foot-off.
  FootEvents model = Strikes({1.0, 4.9});
  model.offs[0] = {1.3};
  const FootEvents hybrid = HybridStrikes(model, Strikes({1.0, 4.5}), kFirst, kLast);
  EXPECT_EQ(hybrid.strikes[0], (std::vector<double>{1.0, 4.9}));
  EXPECT_EQ(hybrid.offs[0], (std::vector<double>{1.3}));
  EXPECT_TRUE(hybrid.strikes[1].empty());
}

}  // namespace
}  // namespace dtfcn

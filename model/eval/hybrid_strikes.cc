#include "model/eval/hybrid_strikes.h"

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "model/eval/gait_score.h"

namespace dtfcn {
namespace {

bool NearAnEnd(double t, double first_s, double last_s) {
  return t < first_s + kRuleEndSeconds || t > last_s - kRuleEndSeconds;
}

}  // namespace

double RuleToModelOffset(const FootEvents& model, const FootEvents& rule, double first_s, double last_s) {
  std::vector<double> differences;
  for (int foot = 0; foot < 2; ++foot) {
    for (double m : model.strikes[foot]) {
      if (NearAnEnd(m, first_s, last_s)) continue;
      const std::vector<double>& r = rule.strikes[foot];
      const auto nearest = std::min_element(r.begin(), r.end(), [m](double a, double b) {
        return std::abs(a - m) < std::abs(b - m);
      });
      if (nearest != r.end() && std::abs(*nearest - m) <= kAlignSeconds) differences.push_back(m - *nearest);
    }
  }
  return differences.empty() ? 0.0 : Median(std::move(differences));
}

FootEvents HybridStrikes(const FootEvents& model, const FootEvents& rule, double first_s, double last_s) {
  const double offset = RuleToModelOffset(model, rule, first_s, last_s);
  FootEvents out;
  out.offs = model.offs;
  for (int foot = 0; foot < 2; ++foot) {
    std::vector<double> at_ends;
    for (double r : rule.strikes[foot]) {
      if (NearAnEnd(r, first_s, last_s)) at_ends.push_back(r + offset);
    }
    std::vector<double>& strikes = out.strikes[foot];
    for (double m : model.strikes[foot]) {
      const bool replaced = std::any_of(at_ends.begin(), at_ends.end(),
                                        [m](double r) { return std::abs(m - r) <= kSameStepSeconds; });
      if (!replaced) strikes.push_back(m);
    }
    strikes.insert(strikes.end(), at_ends.begin(), at_ends.end());
    std::sort(strikes.begin(), strikes.end());
  }
  return out;
}

}  // namespace dtfcn

#include "model/eval/novelty.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "absl/strings/str_cat.h"
#include "model/util/status_macros.h"

namespace dtfcn {
namespace {

constexpr int kQuantiles = 201;  // every 0.5 %

// Lower-triangular Cholesky factor of the symmetric positive definite
// [n][n] matrix `a`, in place; false if it is not positive definite.
bool CholeskyInPlace(std::vector<double>& a, int n) {
  for (int j = 0; j < n; ++j) {
    double d = a[j * n + j];
    for (int k = 0; k < j; ++k) d -= a[j * n + k] * a[j * n + k];
    if (!(d > 0)) return false;
    const double l = std::sqrt(d);
    a[j * n + j] = l;
    for (int i = j + 1; i < n; ++i) {
      double v = a[i * n + j];
      for (int k = 0; k < j; ++k) v -= a[i * n + k] * a[j * n + k];
      a[i * n + j] = v / l;
    }
    for (int k = j + 1; k < n; ++k) a[j * n + k] = 0;
  }
  return true;
}

// The inverse of a lower-triangular [n][n] matrix, itself lower triangular.
std::vector<double> InvertLower(const std::vector<double>& l, int n) {
  std::vector<double> inv(static_cast<size_t>(n) * n, 0.0);
  for (int j = 0; j < n; ++j) {
    inv[j * n + j] = 1.0 / l[j * n + j];
    for (int i = j + 1; i < n; ++i) {
      double v = 0;
      for (int k = j; k < i; ++k) v += l[i * n + k] * inv[k * n + j];
      inv[i * n + j] = -v / l[i * n + i];
    }
  }
  return inv;
}

// Fraction of a fold's frames at or below `v`, from its quantiles.
double QuantileCdf(const float* q, int n, double v) {
  if (v < q[0]) return 0;
  if (v >= q[n - 1]) return 1;
  const int k = static_cast<int>(std::upper_bound(q, q + n, static_cast<float>(v)) - q) - 1;
  const double span = static_cast<double>(q[k + 1]) - q[k];
  const double within = span > 0 ? (v - q[k]) / span : 1.0;
  return (k + within) / (n - 1);
}

// The `fraction` quantile of ascending `sorted`, linear between its values; 0 if empty.
float SortedQuantile(const std::vector<float>& sorted, double fraction) {
  if (sorted.empty()) return 0;
  const double at = std::clamp(fraction, 0.0, 1.0) * static_cast<double>(sorted.size() - 1);
  const size_t lo = static_cast<size_t>(at);
  const size_t hi = std::min(lo + 1, sorted.size() - 1);
  return static_cast<float>(sorted[lo] + (at - lo) * (sorted[hi] - sorted[lo]));
}

// A fold's served_unknown_fraction (one value per quantile threshold q[k])
// at threshold `v`, linear between the quantiles; 0 above the largest score.
double UnknownFractionAt(const float* q, const float* fraction, int n, double v) {
  if (v < q[0]) return fraction[0];
  if (v >= q[n - 1]) return 0;
  const int k = static_cast<int>(std::upper_bound(q, q + n, static_cast<float>(v)) - q) - 1;
  const double span = static_cast<double>(q[k + 1]) - q[k];
  const double within = span > 0 ? (v - q[k]) / span : 1.0;
  return fraction[k] + within * (static_cast<double>(fraction[k + 1]) - fraction[k]);
}

}  // namespace

const std::vector<std::string>& NoveltyScoreNames() {
  static const auto* names = new std::vector<std::string>{"mahalanobis", "energy", "input_range", "max_softmax"};
  return *names;
}

void GaussianFit::Add(std::span<const float> hidden, int label) {
  if (label < 0 || label >= num_classes_ || hidden.empty()) return;
  if (channels_ == 0) {
    channels_ = static_cast<int>(hidden.size());
    sums_.assign(static_cast<size_t>(num_classes_) * channels_, 0.0);
    scatter_.assign(static_cast<size_t>(channels_) * channels_, 0.0);
  }
  if (hidden.size() != static_cast<size_t>(channels_)) return;
  ++frames_;
  ++counts_[label];
  double* sum = sums_.data() + static_cast<size_t>(label) * channels_;
  for (int i = 0; i < channels_; ++i) {
    const double hi = hidden[i];
    sum[i] += hi;
    double* row = scatter_.data() + static_cast<size_t>(i) * channels_;
    for (int j = 0; j <= i; ++j) row[j] += hi * hidden[j];  // lower triangle; mirrored in Fit()
  }
}

absl::StatusOr<v1::NoveltyModel> GaussianFit::Fit() const {
  if (frames_ == 0) return absl::InvalidArgumentError("no training frames to fit the novelty model on");
  const int c = channels_;
  // Within-class covariance: (sum h h^T - sum_k n_k mu_k mu_k^T) / N.
  std::vector<double> cov(static_cast<size_t>(c) * c);
  for (int i = 0; i < c; ++i) {
    for (int j = 0; j <= i; ++j) {
      double v = scatter_[i * c + j];
      for (int k = 0; k < num_classes_; ++k) {
        if (counts_[k] == 0) continue;
        v -= sums_[k * c + i] * sums_[k * c + j] / static_cast<double>(counts_[k]);
      }
      cov[i * c + j] = cov[j * c + i] = v / static_cast<double>(frames_);
    }
  }
  double trace = 0;
  for (int i = 0; i < c; ++i) trace += cov[i * c + i];
  // Channels that never fire (a ReLU that is always 0) have no variance: the
  // ridge gives them some, so that the factorisation exists.
  const double ridge = 1e-3 * trace / c + 1e-6;
  for (int i = 0; i < c; ++i) cov[i * c + i] += ridge;
  if (!CholeskyInPlace(cov, c)) return absl::InternalError("the hidden-layer covariance is not positive definite");
  const std::vector<double> w = InvertLower(cov, c);
  v1::NoveltyModel model;
  model.set_hidden_channels(c);
  model.set_frames(frames_);
  for (double v : w) model.add_whitening(static_cast<float>(v));
  for (int k = 0; k < num_classes_; ++k) {
    if (counts_[k] == 0) continue;
    model.add_classes(k);
    for (int i = 0; i < c; ++i) {
      double z = 0;
      for (int j = 0; j <= i; ++j) z += w[i * c + j] * sums_[k * c + j] / static_cast<double>(counts_[k]);
      model.add_whitened_means(static_cast<float>(z));
    }
  }
  return model;
}

absl::StatusOr<MahalanobisScorer> MahalanobisScorer::Create(const v1::NoveltyModel& model, int channels) {
  const int64_t c = channels;
  if (model.hidden_channels() != channels || model.whitening_size() != c * c || model.classes_size() == 0 ||
      model.whitened_means_size() != model.classes_size() * c) {
    return absl::InvalidArgumentError(absl::StrCat("the novelty model does not fit a network with ", channels,
                                                   " hidden channels (it has ", model.hidden_channels(), ")"));
  }
  MahalanobisScorer scorer;
  scorer.channels_ = channels;
  scorer.whitening_.assign(model.whitening().begin(), model.whitening().end());
  scorer.means_.assign(model.whitened_means().begin(), model.whitened_means().end());
  return scorer;
}

float MahalanobisScorer::Score(const float* hidden, float* z) const {
  const int c = channels_;
  for (int i = 0; i < c; ++i) {
    const float* row = whitening_.data() + static_cast<size_t>(i) * c;
    float v = 0;
    for (int j = 0; j <= i; ++j) v += row[j] * hidden[j];
    z[i] = v;
  }
  float best = std::numeric_limits<float>::infinity();
  for (size_t m = 0; m < means_.size(); m += c) {
    float d = 0;
    for (int i = 0; i < c; ++i) {
      const float e = z[i] - means_[m + i];
      d += e * e;
    }
    best = std::min(best, d);
  }
  return best;
}

float EnergyScore(std::span<const float> logits, double temperature) {
  double top = -std::numeric_limits<double>::infinity();
  for (float z : logits) top = std::max(top, z / temperature);
  double sum = 0;
  for (float z : logits) sum += std::exp(z / temperature - top);
  return static_cast<float>(-temperature * (top + std::log(sum)));
}

float MaxSoftmaxScore(std::span<const float> logits, double temperature) {
  double top = -std::numeric_limits<double>::infinity();
  for (float z : logits) top = std::max(top, z / temperature);
  double sum = 0;
  for (float z : logits) sum += std::exp(z / temperature - top);
  return static_cast<float>(1.0 - 1.0 / sum);
}

float InputRangeScore(std::span<const float> column) {
  double outside = 0;
  for (float x : column) outside += std::max(0.0f, -x) + std::max(0.0f, x - 1.0f);
  return static_cast<float>(outside);
}

v1::NoveltyStats SummarizeNoveltyScores(const std::vector<std::vector<float>>& scores) {
  v1::NoveltyStats stats;
  stats.set_quantiles_per_score(kQuantiles);
  for (size_t s = 0; s < scores.size(); ++s) {
    stats.add_scores(NoveltyScoreNames()[s]);
    std::vector<float> sorted = scores[s];
    std::sort(sorted.begin(), sorted.end());
    stats.set_frames(static_cast<int64_t>(sorted.size()));
    for (int k = 0; k < kQuantiles; ++k) {
      stats.add_quantiles(SortedQuantile(sorted, static_cast<double>(k) / (kQuantiles - 1)));
    }
  }
  return stats;
}

absl::StatusOr<v1::NoveltyThresholds> FitNoveltyThresholds(std::span<const v1::NoveltyStats* const> folds,
                                                            double known_fraction) {
  if (folds.empty()) return absl::InvalidArgumentError("no folds' novelty statistics");
  const v1::NoveltyStats& first = *folds.front();
  const int q = first.quantiles_per_score();
  int64_t frames = 0;
  for (const v1::NoveltyStats* f : folds) {
    if (f->quantiles_per_score() != q || q < 2 || f->scores_size() != first.scores_size() ||
        !std::equal(f->scores().begin(), f->scores().end(), first.scores().begin()) ||
        f->quantiles_size() != f->scores_size() * q) {
      return absl::InvalidArgumentError("the folds' novelty statistics differ in layout");
    }
    frames += f->frames();
  }
  if (frames == 0) return absl::InvalidArgumentError("no held-out frames to set the novelty threshold on");
  v1::NoveltyThresholds out;
  out.set_served_score(kServedNoveltyScore);
  out.set_known_fraction(known_fraction);
  out.set_frames(frames);
  for (int s = 0; s < first.scores_size(); ++s) {
    out.add_scores(first.scores(s));
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (const v1::NoveltyStats* f : folds) {
      if (f->frames() == 0) continue;
      lo = std::min<double>(lo, f->quantiles(s * q));
      hi = std::max<double>(hi, f->quantiles(s * q + q - 1));
    }
    // The pooled distribution's quantile, by bisection on its CDF.
    for (int it = 0; it < 100 && hi > lo; ++it) {
      const double mid = 0.5 * (lo + hi);
      double below = 0;
      for (const v1::NoveltyStats* f : folds) {
        if (f->frames() > 0) below += f->frames() * QuantileCdf(f->quantiles().data() + s * q, q, mid);
      }
      (below / frames < known_fraction ? lo : hi) = mid;
    }
    out.add_thresholds(static_cast<float>(hi));
  }
  const int served = static_cast<int>(std::find(first.scores().begin(), first.scores().end(), kServedNoveltyScore) -
                                      first.scores().begin());
  if (served == first.scores_size()) return out;
  // The scale, where every fold with frames knows its training quantile.
  double train_quantiles = 0;
  bool scaled = true;
  for (const v1::NoveltyStats* f : folds) {
    if (f->frames() == 0) continue;
    scaled = scaled && f->served_train_quantile() > 0;
    train_quantiles += f->frames() * static_cast<double>(f->served_train_quantile());
  }
  if (scaled && train_quantiles > 0) out.set_served_scale(out.thresholds(served) / (train_quantiles / frames));
  // The held-out unknown fraction, where every fold with frames measured it.
  double unknown = 0;
  for (const v1::NoveltyStats* f : folds) {
    if (f->frames() == 0) continue;
    if (f->served_unknown_fraction_size() != q) return out;
    const float threshold = ScaledThreshold(out, out.thresholds(served), f->served_train_quantile());
    unknown += f->frames() *
               UnknownFractionAt(f->quantiles().data() + served * q, f->served_unknown_fraction().data(), q, threshold);
  }
  out.set_unknown_fraction(unknown / frames);
  return out;
}

float ScoreQuantile(std::vector<float> values, double fraction) {
  std::sort(values.begin(), values.end());
  return SortedQuantile(values, fraction);
}

float ServedTrainQuantile(const std::vector<std::vector<float>>& scores) {
  const auto& names = NoveltyScoreNames();
  const size_t s = static_cast<size_t>(std::find(names.begin(), names.end(), kServedNoveltyScore) - names.begin());
  return s < scores.size() ? ScoreQuantile(scores[s], kKnownFraction) : 0.0f;
}

float ScaledThreshold(const v1::NoveltyThresholds& thresholds, float pooled, float train_quantile) {
  if (thresholds.served_scale() <= 0 || train_quantile <= 0) return pooled;
  return static_cast<float>(thresholds.served_scale() * train_quantile);
}

void AddServedUnknownFractions(const std::vector<std::vector<float>>& scores, std::span<const size_t> take_ends,
                               int min_frames, v1::NoveltyStats* stats) {
  stats->clear_served_unknown_fraction();
  const int q = stats->quantiles_per_score();
  const int s = static_cast<int>(std::find(stats->scores().begin(), stats->scores().end(), kServedNoveltyScore) -
                                 stats->scores().begin());
  if (s == stats->scores_size() || stats->quantiles_size() < (s + 1) * q || scores.size() <= static_cast<size_t>(s)) {
    return;
  }
  const std::vector<float>& served = scores[s];
  for (int k = 0; k < q; ++k) {
    int64_t flagged = 0;
    size_t begin = 0;
    for (size_t end : take_ends) {
      UnknownRun run(stats->quantiles(s * q + k), min_frames);
      for (size_t t = begin; t < end && t < served.size(); ++t) flagged += run.Next(served[t]);
      begin = end;
    }
    stats->add_served_unknown_fraction(served.empty() ? 0.0f
                                                      : static_cast<float>(static_cast<double>(flagged) / served.size()));
  }
}

bool ServedThreshold(const v1::NoveltyThresholds& thresholds, float* threshold) {
  for (int i = 0; i < thresholds.scores_size() && i < thresholds.thresholds_size(); ++i) {
    if (thresholds.scores(i) == thresholds.served_score()) {
      *threshold = thresholds.thresholds(i);
      return true;
    }
  }
  return false;
}

int MinUnknownFrames(double model_rate) {
  return std::max(1, static_cast<int>(std::floor(kMinUnknownSeconds * model_rate + 1e-9)));
}

absl::StatusOr<std::optional<ServedNovelty>> ServedNoveltyOf(const v1::ModelCard& card) {
  float threshold = 0;
  if (card.novelty().hidden_channels() == 0 || !ServedThreshold(card.cross_validation().novelty(), &threshold)) {
    return std::nullopt;
  }
  if (card.cross_validation().novelty().served_score() != kServedNoveltyScore) {
    return absl::InvalidArgumentError(absl::StrCat("the card serves novelty score '",
                                                   card.cross_validation().novelty().served_score(),
                                                   "', this build only ", kServedNoveltyScore));
  }
  ASSIGN_OR_RETURN(MahalanobisScorer scorer, MahalanobisScorer::Create(card.novelty(), card.novelty().hidden_channels()));
  return ServedNovelty{
      .scorer = std::move(scorer),
      .threshold = ScaledThreshold(card.cross_validation().novelty(), threshold, card.novelty().train_quantile()),
      .pooled_threshold = threshold,
      .min_frames = MinUnknownFrames(card.frame_rate())};
}

void TrailingMean(int window, std::vector<float>* values) {
  if (window <= 1) return;
  std::vector<float>& v = *values;
  std::vector<float> out(v.size());
  double sum = 0;
  for (size_t t = 0; t < v.size(); ++t) {
    sum += v[t];
    if (t >= static_cast<size_t>(window)) sum -= v[t - window];
    out[t] = static_cast<float>(sum / static_cast<double>(std::min<size_t>(t + 1, window)));
  }
  v = std::move(out);
}

double Auroc(std::span<const float> known, std::span<const float> novel) {
  if (known.empty() || novel.empty()) return 0;
  std::vector<float> sorted(known.begin(), known.end());
  std::sort(sorted.begin(), sorted.end());
  double wins = 0;
  for (float x : novel) {
    const auto lo = std::lower_bound(sorted.begin(), sorted.end(), x);
    const auto hi = std::upper_bound(lo, sorted.end(), x);
    wins += static_cast<double>(lo - sorted.begin()) + 0.5 * static_cast<double>(hi - lo);
  }
  return wins / (static_cast<double>(sorted.size()) * static_cast<double>(novel.size()));
}

double FalsePositiveRateAt(std::span<const float> known, std::span<const float> novel, double tpr) {
  if (known.empty() || novel.empty()) return 0;
  std::vector<float> sorted(novel.begin(), novel.end());
  std::sort(sorted.begin(), sorted.end());
  // The highest threshold that still flags `tpr` of the novel frames (score >= it).
  const size_t at = static_cast<size_t>(std::floor((1.0 - tpr) * static_cast<double>(sorted.size())));
  const float threshold = sorted[std::min(at, sorted.size() - 1)];
  int64_t flagged = 0;
  for (float x : known) flagged += x >= threshold;
  return static_cast<double>(flagged) / static_cast<double>(known.size());
}

}  // namespace dtfcn

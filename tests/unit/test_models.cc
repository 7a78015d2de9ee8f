#include "tests/unit/test_models.h"

#include <torch/torch.h>

#include <cstdlib>
#include <iostream>

#include "model/encode/body.h"
#include "model/encode/encode.h"
#include "model/eval/novelty.h"
#include "model/io/kinematics.h"

namespace dtfcn::testing {

namespace {

const Motion& Cmu0101() {
  static const Motion* cmu = [] {
    auto motion = ReadMotionFromBvhFile(std::string(DTFCN_TEST_BVH_DIR) + "/01_01.bvh");
    if (!motion.ok()) {
      std::cerr << motion.status() << "\n";
      std::abort();
    }
    return new Motion(*std::move(motion));
  }();
  return *cmu;
}

}  // namespace

void AddNoveltyModel(ModelBundle* b, double known_fraction) {
  Motion take = Cmu0101();
  if (b->card.body() == kCanonicalBody) take = *MapToCanonicalBody(take, nullptr);
  const MotionImage image = EncodeMotion(ResampleMotion(take, b->card.frame_rate()), b->stats);
  torch::NoGradGuard no_grad;
  torch::Tensor x = torch::from_blob(const_cast<float*>(image.data.data()), {1, 3, image.joints, image.frames});
  torch::Tensor hidden;
  const torch::Tensor labels = b->network->ForwardWithHidden(x, torch::Tensor(), &hidden).argmax(1)[0].contiguous();
  const torch::Tensor rows = hidden[0].transpose(0, 1).contiguous();  // [T, C]
  const int64_t c = rows.size(1), t = rows.size(0);
  GaussianFit fit(b->card.label_names_size());
  for (int64_t i = 0; i < t; ++i) {
    fit.Add({rows.data_ptr<float>() + i * c, static_cast<size_t>(c)}, static_cast<int>(labels.data_ptr<int64_t>()[i]));
  }
  *b->card.mutable_novelty() = *fit.Fit();
  const MahalanobisScorer scorer = *MahalanobisScorer::Create(b->card.novelty(), static_cast<int>(c));
  std::vector<std::vector<float>> scores(kNumNoveltyScores);
  std::vector<float> scratch(c);
  for (int64_t i = 0; i < t; ++i) {
    const float s = scorer.Score(rows.data_ptr<float>() + i * c, scratch.data());
    for (auto& column : scores) column.push_back(s);  // every score the same: only the served one matters here
  }
  // The same frames stand for the training and the held-out ones, so the
  // scaled threshold equals the pooled one.
  v1::NoveltyStats stats = SummarizeNoveltyScores(scores);
  const size_t take_ends[] = {static_cast<size_t>(t)};
  AddServedUnknownFractions(scores, take_ends, MinUnknownFrames(b->card.frame_rate()), &stats);
  b->card.mutable_novelty()->set_train_quantile(ServedTrainQuantile(scores));
  stats.set_served_train_quantile(b->card.novelty().train_quantile());
  const v1::NoveltyStats* folds[] = {&stats};
  *b->card.mutable_cross_validation()->mutable_novelty() = *FitNoveltyThresholds(folds, known_fraction);
}

ModelBundle TinyCmuModel(const TinyModelOptions& o) {
  const Motion* cmu = &Cmu0101();
  ModelBundle b;
  Motion take = *cmu;
  if (o.body == kCanonicalBody) {
    take = *MapToCanonicalBody(*cmu, nullptr);
    b.card.set_body(kCanonicalBody);
    if (o.upper_body_optional) b.card.mutable_training()->set_upper_body_dropout(0.25f);
  }
  v1::ArchitectureConfig& a = *b.card.mutable_architecture();
  a.set_name(o.arch);
  a.set_kernel_width(o.kernel_width);
  a.set_channels(o.channels);
  a.set_num_joints(take.num_joints());
  a.set_num_classes(o.num_labels);
  if (o.max_lookahead_frames >= 0) a.set_max_lookahead_frames(o.max_lookahead_frames);
  if (absl::Status s = CompleteArchitecture(&a); !s.ok()) {
    std::cerr << s << "\n";
    std::abort();
  }
  for (int k = 0; k < o.num_labels; ++k) b.card.add_label_names("l" + std::to_string(k));
  for (const std::string& j : take.joint_names) b.card.add_joint_names(j);
  b.card.set_frame_rate(o.frame_rate);
  const Motion resampled = ResampleMotion(take, o.frame_rate);
  const Motion* motions[] = {&resampled};
  b.stats = *FitNormalization(motions, *DefaultStatsLayout(take.joint_names, BodyFrame::kBodyFrame));
  StatsToProto(b.stats, b.card.mutable_normalization());
  torch::manual_seed(o.seed);
  b.network = *CreateNetwork(a);
  b.network->module()->eval();
  return b;
}

}  // namespace dtfcn::testing

#include "tests/unit/test_models.h"

#include <torch/torch.h>

#include <cstdlib>
#include <iostream>

#include "model/encode/body.h"
#include "model/io/kinematics.h"

namespace dtfcn::testing {

ModelBundle TinyCmuModel(const TinyModelOptions& o) {
  static const Motion* cmu = [] {
    auto motion = ReadMotionFromBvhFile(std::string(DTFCN_TEST_BVH_DIR) + "/01_01.bvh");
    if (!motion.ok()) {
      std::cerr << motion.status() << "\n";
      std::abort();
    }
    return new Motion(*std::move(motion));
  }();
  ModelBundle b;
  Motion take = *cmu;
  if (o.body == kCanonicalBody) {
    take = *MapToCanonicalBody(*cmu, nullptr);
    b.card.set_body(kCanonicalBody);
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

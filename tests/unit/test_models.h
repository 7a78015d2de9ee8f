// Small untrained models on the CMU skeleton for tests that exercise the
// plumbing (packages, repository, streaming, server), not accuracy.
#ifndef DTFCN_TESTS_UNIT_TEST_MODELS_H_
#define DTFCN_TESTS_UNIT_TEST_MODELS_H_

#include <cstdint>
#include <string>

#include "model/package/package.h"

namespace dtfcn::testing {

struct TinyModelOptions {
  std::string arch = "dtfcn";
  int kernel_width = 0;  // 0 = the architecture's default
  int channels = 8;
  int num_labels = 3;    // named l0, l1, ...
  double frame_rate = 60;
  uint64_t seed = 1;
  // ArchitectureConfig.max_lookahead_frames; negative = unset.
  int64_t max_lookahead_frames = -1;
  // "canonical": a model of the canonical body (01_01 mapped onto it by the cmu map).
  std::string body;
  // A canonical-body card that says it was trained with absent upper bodies
  // (training.upper_body_dropout), so that it takes lower-body marker sets.
  bool upper_body_optional = false;
};

// A randomly initialised network (in eval mode) with a complete card: the
// 31 CMU joints of 01_01.bvh (or the canonical points), normalisation fitted
// on that take at the model's rate.
ModelBundle TinyCmuModel(const TinyModelOptions& options = {});

// Gives the bundle a novelty model (model/eval/novelty.h) fitted on its own
// hidden layer over 01_01 (each frame under its argmax label), and a served
// threshold that `known_fraction` of those frames' scores stay at or below:
// with 0.5, about half of 01_01's frames are above it.
void AddNoveltyModel(ModelBundle* bundle, double known_fraction);

}  // namespace dtfcn::testing

#endif  // DTFCN_TESTS_UNIT_TEST_MODELS_H_

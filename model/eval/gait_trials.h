// Real walking trials scored against their lab's foot events: a model's
// strikes (where its steps end), the Zeni rule's strikes and foot-offs, and
// the hybrid of the two (hybrid_strikes.h), by the same scoring (gait_score.h).
#ifndef DTFCN_MODEL_EVAL_GAIT_TRIALS_H_
#define DTFCN_MODEL_EVAL_GAIT_TRIALS_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "dtfcn/v1/model.pb.h"
#include "model/eval/gait_score.h"
#include "model/eval/gait_table.h"
#include "model/io/dataset.h"
#include "model/package/package.h"
#include "model/package/servable.h"

namespace dtfcn {

struct GaitTrialScore {
  std::string path;
  int64_t frames = 0;
  double frame_rate = 0;
  std::string skeleton_map;  // the map the model read the trial with
  GaitTrialScores scores;
  GaitTrialEvents events;
};

// The trial at `path` (a C3D with foot events) segmented by `servable`, run
// through the Zeni rule, and the two combined. NOT_FOUND if the file has no foot
// events; the reader's and the model's errors otherwise, naming the file.
absl::StatusOr<GaitTrialScore> ScoreGaitTrial(const Servable& servable, const std::string& path);

// A fold's test takes that are C3D trials with foot events, scored by the
// fold's model (`model`) into result->gait_trials, each named by its path in
// the dataset folder (C3D takes without foot events are skipped). Nothing
// is built when the fold has no C3D take.
absl::Status ScoreGaitTrialsOfFold(const Dataset& dataset, const std::vector<int>& test, ModelBundle model,
                                   v1::FoldResult* result);

// The C3D files under `folder` (recursively, sorted) that carry foot events.
absl::StatusOr<std::vector<std::string>> GaitTrialsIn(const std::string& folder);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_EVAL_GAIT_TRIALS_H_

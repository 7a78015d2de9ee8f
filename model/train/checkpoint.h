// A fold's checkpoint: the weights, the optimiser's state, the dropout
// generator's state and the epochs' history, written atomically after every
// epoch, so that a rerun resumes to exactly the result of an uninterrupted run.
#ifndef DTFCN_MODEL_TRAIN_CHECKPOINT_H_
#define DTFCN_MODEL_TRAIN_CHECKPOINT_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "model/io/dataset.h"
#include "model/train/train.h"

namespace at {
struct Generator;
}
namespace torch::nn {
class Module;
}
namespace torch::optim {
class Optimizer;
}

namespace dtfcn {

// Per epoch so far.
struct TrainingHistory {
  std::vector<double> loss, accuracy, seconds;
};

// What a checkpoint must agree with to be resumed: the options, the data and the fold.
std::string CheckpointSignature(const TrainOptions& options, const Dataset& dataset, int fold);
// fold_N.pt, or final.pt for the final fit (fold -1), in options.checkpoint_dir.
std::string CheckpointPath(const TrainOptions& options, int fold);

absl::Status SaveCheckpoint(const std::string& path, const std::string& signature, torch::nn::Module& module,
                            torch::optim::Optimizer& optimizer, at::Generator& rng, int epoch,
                            const TrainingHistory& history);
// Returns the last finished epoch (0 when there is no checkpoint);
// FAILED_PRECONDITION for a checkpoint of other options or data.
absl::StatusOr<int> LoadCheckpoint(const std::string& path, const std::string& signature, torch::nn::Module& module,
                                   torch::optim::Optimizer& optimizer, at::Generator& rng, TrainingHistory* history);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_TRAIN_CHECKPOINT_H_

// Offline training commands of the `dtfcn` tool: train (local CV + publish), eval.
#ifndef DTFCN_CLIENT_CLI_TRAIN_COMMANDS_H_
#define DTFCN_CLIENT_CLI_TRAIN_COMMANDS_H_

#include <ostream>
#include <string>

#include "absl/status/status.h"
#include "model/train/train.h"

namespace dtfcn::cli {

struct TrainCommandOptions {
  std::string data_dir;
  TrainOptions train;
  std::string publish_dir;   // REPO/NAME; empty = do not publish
  std::string results_json;  // write the CrossValidation here; empty = no file
  bool quiet_epochs = false;  // only fold summaries
  int only_fold = 0;          // 1-based; 0 = every fold
};
absl::Status RunTrain(const TrainCommandOptions& options, std::ostream& out);

// Prints frame accuracy, edit, F1@k and the confusion matrix of a package on a dataset.
absl::Status RunEval(const std::string& package_dir, const std::string& data_dir, std::ostream& out);

// The CV table (per fold train/test accuracy and segment metrics, mean ± std).
std::string FormatCrossValidation(const v1::CrossValidation& cv);

}  // namespace dtfcn::cli

#endif  // DTFCN_CLIENT_CLI_TRAIN_COMMANDS_H_

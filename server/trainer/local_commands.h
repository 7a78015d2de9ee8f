// `dtfcn-trainer train` and `dtfcn-trainer eval`: cross-validation and
// evaluation on this machine, without the service (study scripts, a quick
// experiment). Their flags are model/train/train_flags.h's and local_commands.cc's.
//
//   dtfcn-trainer train --data DIR [--arch dtfcn] [--folds 7] [--epochs 100] [--out REPO/NAME] [--fold I]
//   dtfcn-trainer eval --model REPO/NAME/VERSION --data DIR
#ifndef DTFCN_SERVER_TRAINER_LOCAL_COMMANDS_H_
#define DTFCN_SERVER_TRAINER_LOCAL_COMMANDS_H_

#include <ostream>

#include "absl/status/status.h"

namespace dtfcn::server {

// Prints per-epoch progress and the CV table; with --out publishes the final
// fit as the next version of REPO/NAME. `fold` >= 0 runs that fold alone (0-based).
absl::Status RunLocalTrain(int threads, int fold, std::ostream& out);

// Frame accuracy, edit score, F1@{10,25,50} and the confusion matrix of a package on a dataset.
absl::Status RunLocalEval(int threads, std::ostream& out);

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_TRAINER_LOCAL_COMMANDS_H_

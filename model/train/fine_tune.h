// Fine-tuning: training that starts from a published model's weights
// (`dtfcn-trainer train --init_from`, JobSpec.init_from), so that a few real
// trials teach a model that learnt from many synthetic takes.
//
// The new model keeps what the parent's weights were learnt against: its
// architecture, body, frame rate and normalisation (refitting the
// normalisation on the new data would move every input the weights know).
// The data's labels are mapped by name onto the parent's label order, so a
// dataset of real walks labelled left_step/right_step fine-tunes a model of
// every motion; the card keeps the parent's labels and records the parent
// and both datasets (ModelCard.fine_tuned_from).
#ifndef DTFCN_MODEL_TRAIN_FINE_TUNE_H_
#define DTFCN_MODEL_TRAIN_FINE_TUNE_H_

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "dtfcn/v1/model.pb.h"
#include "model/io/dataset.h"
#include "model/train/train.h"

namespace dtfcn {

// Loads options->init_from into options->parent and makes `options` and
// `dataset` those of a fine-tuning of it:
// - architecture: the parent's. A field options->architecture sets (name,
//   widths, depth, bidirectional, a lookahead budget) must agree with it;
//   dropout may differ (it is a training choice).
// - body: the parent's (options->body empty or the same); on its own
//   skeleton, the dataset's joints must be the parent's.
// - frame rate: the parent's (options->frame_rate 0 or the same).
// - labels: every label of the dataset must be one of the parent's; the
//   dataset's labels are renumbered in the parent's order.
// - replay: its labels must be among the parent's too, and are renumbered
//   alike (a replay without init_from is refused).
// INVALID_ARGUMENT naming what disagrees; the package's own errors when it
// does not load. A no-op when init_from is empty.
absl::Status AdoptParent(TrainOptions* options, Dataset* dataset);

// The checks of AdoptParent that need only the parent's card: the asked
// architecture and body agree with it, every label in `labels` is one of its.
// `package` names the parent in the messages. (The trainer service checks a
// job spec with it at submission, before the job loads its data.)
absl::Status CheckParentFits(const v1::ModelCard& parent, const std::string& package,
                             const v1::ArchitectureConfig& asked, const std::string& body,
                             const std::vector<std::string>& labels);

// What the card of a model trained from `options` records of its parent
// (empty when it had none).
v1::ParentModel ParentOf(const TrainOptions& options);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_TRAIN_FINE_TUNE_H_

#include "client/lib/train_flags.h"

#include <string>

#include "absl/flags/flag.h"

ABSL_FLAG(std::string, arch, "dtfcn", "train: the architecture (an unknown name is refused with the list of known ones)");
ABSL_FLAG(int, channels, 0, "train: hidden channels (0 = the architecture's default)");
ABSL_FLAG(int, kernel_width, 0, "train: temporal kernel width w (0 = default; dtfcn 2..5)");
ABSL_FLAG(int, layers, 0, "train: dilated / recurrent layers (0 = default)");
ABSL_FLAG(double, dropout, 0.0, "train: dropout probability of hidden layers");
ABSL_FLAG(bool, bidirectional, false, "train: bidirectional LSTM");
ABSL_FLAG(int, folds, 7, "train: cross-validation folds (contiguous blocks of sequences)");
ABSL_FLAG(int, epochs, 100, "train: epochs per fold");
ABSL_FLAG(int, batch_size, 4, "train: sequences per batch (padded and masked)");
ABSL_FLAG(double, lr, 1e-3, "train: Adam learning rate");
ABSL_FLAG(double, weight_decay, 0.0, "train: Adam weight decay");
ABSL_FLAG(uint64_t, seed, 1, "train, synth: random seed (same seed, same weights or data)");
ABSL_FLAG(double, label_noise, 0.0, "train: fraction of training labels corrupted (0..1)");
ABSL_FLAG(double, smoothing, 0.0, "train: weight of the temporal smoothing loss (MS-TCN uses 0.15)");
ABSL_FLAG(std::string, body, "",
          "train: \"canonical\" maps every take onto the canonical body first (the model then serves any rig a "
          "skeleton map covers); empty = the dataset's own joints");
ABSL_FLAG(double, max_grad_norm, 0.0, "train: clip gradients to this L2 norm (0 = default 1.0, negative = off)");

namespace dtfcn {

std::string BodyFromFlags() { return absl::GetFlag(FLAGS_body); }

v1::ArchitectureConfig ArchitectureFromFlags() {
  v1::ArchitectureConfig a;
  a.set_name(absl::GetFlag(FLAGS_arch));
  a.set_channels(absl::GetFlag(FLAGS_channels));
  a.set_kernel_width(absl::GetFlag(FLAGS_kernel_width));
  a.set_num_layers(absl::GetFlag(FLAGS_layers));
  a.set_dropout(static_cast<float>(absl::GetFlag(FLAGS_dropout)));
  a.set_bidirectional(absl::GetFlag(FLAGS_bidirectional));
  return a;
}

v1::TrainingParams TrainingFromFlags() {
  v1::TrainingParams t;
  t.set_folds(absl::GetFlag(FLAGS_folds));
  t.set_epochs(absl::GetFlag(FLAGS_epochs));
  t.set_batch_size(absl::GetFlag(FLAGS_batch_size));
  t.set_learning_rate(static_cast<float>(absl::GetFlag(FLAGS_lr)));
  t.set_weight_decay(static_cast<float>(absl::GetFlag(FLAGS_weight_decay)));
  t.set_seed(absl::GetFlag(FLAGS_seed));
  t.set_label_noise(static_cast<float>(absl::GetFlag(FLAGS_label_noise)));
  t.set_smoothing_weight(static_cast<float>(absl::GetFlag(FLAGS_smoothing)));
  t.set_max_grad_norm(static_cast<float>(absl::GetFlag(FLAGS_max_grad_norm)));
  return t;
}

}  // namespace dtfcn

#include "model/train/train_flags.h"

#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/numbers.h"

// Valueless unless given, so that a fine-tuning (--init_from) keeps its parent's.
ABSL_FLAG(std::optional<std::string>, arch, std::nullopt,
          "train: the architecture (unset: dtfcn; an unknown name is refused with the list of known ones; with "
          "--init_from, the parent's)");
ABSL_FLAG(int, channels, 0, "train: hidden channels (0 = the architecture's default)");
ABSL_FLAG(int, kernel_width, 0, "train: temporal kernel width w (0 = default; dtfcn 2..5)");
ABSL_FLAG(int, layers, 0, "train: dilated / recurrent layers (0 = default)");
ABSL_FLAG(double, dropout, 0.0, "train: dropout probability of hidden layers");
ABSL_FLAG(bool, bidirectional, false, "train: bidirectional LSTM");
ABSL_FLAG(double, lookahead_seconds, -1,
          "train: lookahead budget, at most this many seconds of future per label (0 = causal; dtfcn keeps its "
          "receptive field and takes the rest from the past); negative = the architecture's own (dtfcn: half)");
ABSL_FLAG(int64_t, lookahead_frames, -1,
          "train: the lookahead budget in frames at the model's rate instead (negative = unset)");
ABSL_FLAG(int, folds, 7, "train: cross-validation folds (contiguous blocks of sequences)");
ABSL_FLAG(int, epochs, 100, "train: epochs per fold");
ABSL_FLAG(int, batch_size, 4, "train: sequences per batch (padded and masked)");
ABSL_FLAG(double, lr, 1e-3, "train: Adam learning rate");
ABSL_FLAG(double, weight_decay, 0.0, "train: Adam weight decay");
ABSL_FLAG(uint64_t, seed, 1, "train, synth: random seed (same seed, same weights or data)");
ABSL_FLAG(double, label_noise, 0.0, "train: fraction of training labels corrupted (0..1)");
ABSL_FLAG(double, smoothing, 0.0, "train: weight of the temporal smoothing loss (MS-TCN uses 0.15)");
ABSL_FLAG(double, crop_share, 0.0,
          "train: share of the training takes, drawn each epoch, cut to a random window (half to all of their "
          "frames); short lab trials need it (0 = off)");
ABSL_FLAG(bool, mirror, false,
          "train, canonical body: every training take also trains mirrored, left and right swapped (a performer's "
          "steps of one foot teach the other's); each epoch draws the take or its mirror image");
ABSL_FLAG(double, time_stretch, 0,
          "train: s in (1, 2]: every training take also trains played at 1/s, 1/sqrt(s), sqrt(s) and s times its "
          "speed (a few performers' cadences teach a range); each epoch draws one (0 = off)");
ABSL_FLAG(std::string, body, "",
          "train: \"canonical\" maps every take onto the canonical body first (the model then serves any rig a "
          "skeleton map covers); empty = the dataset's own joints");
ABSL_FLAG(double, upper_body_dropout, -1,
          "train, canonical body: share of each epoch's training takes whose upper body is marked absent, so that "
          "the model also segments lower-body marker sets (0 = never; negative = the default, 0.25)");
ABSL_FLAG(std::vector<std::string>, provisional_delays, {},
          "train: also score the test folds on provisional labels this many seconds after each frame (what a "
          "stream gives before the lookahead has arrived), e.g. 0,0.25,0.5");
ABSL_FLAG(std::string, init_from, "",
          "train: fine-tune: start from the weights of this published model, keeping its architecture, body, rate, "
          "normalisation and labels (dtfcn-trainer train: a package folder REPO/NAME/VERSION; dtfcn train submit: "
          "NAME/VERSION of the trainer's repository)");
ABSL_FLAG(double, max_grad_norm, 0.0, "train: clip gradients to this L2 norm (0 = default 1.0, negative = off)");

namespace dtfcn {

std::string BodyFromFlags() { return absl::GetFlag(FLAGS_body); }

std::string InitFromFlag() { return absl::GetFlag(FLAGS_init_from); }

v1::ArchitectureConfig ArchitectureFromFlags() {
  v1::ArchitectureConfig a;
  if (const std::optional<std::string> arch = absl::GetFlag(FLAGS_arch)) a.set_name(*arch);
  a.set_channels(absl::GetFlag(FLAGS_channels));
  a.set_kernel_width(absl::GetFlag(FLAGS_kernel_width));
  a.set_num_layers(absl::GetFlag(FLAGS_layers));
  a.set_dropout(static_cast<float>(absl::GetFlag(FLAGS_dropout)));
  a.set_bidirectional(absl::GetFlag(FLAGS_bidirectional));
  if (const double seconds = absl::GetFlag(FLAGS_lookahead_seconds); seconds >= 0) a.set_max_lookahead_seconds(seconds);
  if (const int64_t frames = absl::GetFlag(FLAGS_lookahead_frames); frames >= 0) a.set_max_lookahead_frames(frames);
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
  t.set_crop_share(static_cast<float>(absl::GetFlag(FLAGS_crop_share)));
  t.set_mirror_takes(absl::GetFlag(FLAGS_mirror));
  t.set_time_stretch(static_cast<float>(absl::GetFlag(FLAGS_time_stretch)));
  t.set_max_grad_norm(static_cast<float>(absl::GetFlag(FLAGS_max_grad_norm)));
  if (const double share = absl::GetFlag(FLAGS_upper_body_dropout); share >= 0 || std::isnan(share)) {
    t.set_upper_body_dropout(static_cast<float>(share));  // CompleteTrainOptions checks the range
  }
  for (const std::string& delay : absl::GetFlag(FLAGS_provisional_delays)) {
    double seconds = 0;
    // An unparsable delay becomes NaN, which CompleteTrainOptions refuses with the field's name.
    t.add_provisional_delay_seconds(absl::SimpleAtod(delay, &seconds) ? seconds : std::nan(""));
  }
  return t;
}

}  // namespace dtfcn

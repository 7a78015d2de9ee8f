// The architecture and training flags of every command that describes a
// training run: `dtfcn train submit` (sent to dtfcn-trainer as a JobSpec)
// and `dtfcn-trainer train` (local cross-validation). One set, so that a
// flag means the same in both; the binaries' --help lists them.
#ifndef DTFCN_MODEL_TRAIN_TRAIN_FLAGS_H_
#define DTFCN_MODEL_TRAIN_TRAIN_FLAGS_H_

#include <cstdint>
#include <string>

#include "absl/flags/declare.h"
#include "dtfcn/v1/model.pb.h"

ABSL_DECLARE_FLAG(uint64_t, seed);  // also the seed of `dtfcn synth`

namespace dtfcn {

// The file defining the flags, for absl::FlagsUsageConfig::contains_help_flags.
inline constexpr char kTrainFlagsFile[] = "model/train/train_flags.cc";

// --arch (unset unless given), --channels, --kernel_width, --layers, --dropout, --bidirectional,
// --lookahead_seconds / --lookahead_frames.
v1::ArchitectureConfig ArchitectureFromFlags();
// --folds, --epochs, --batch_size, --lr, --weight_decay, --seed,
// --label_noise, --smoothing, --max_grad_norm, --provisional_delays (threads
// are each binary's own).
v1::TrainingParams TrainingFromFlags();
// --body: "" (the dataset's own joints) or "canonical".
std::string BodyFromFlags();
// --init_from: the model a fine-tuning starts from ("" = none).
std::string InitFromFlag();

}  // namespace dtfcn

#endif  // DTFCN_MODEL_TRAIN_TRAIN_FLAGS_H_

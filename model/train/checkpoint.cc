#include "model/train/checkpoint.h"

#include <torch/torch.h>

#include <filesystem>
#include <mutex>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "model/util/file_util.h"
#include "model/util/sha256.h"

namespace dtfcn {
namespace {

namespace fs = std::filesystem;

std::vector<double> ToVector(const torch::Tensor& t) {
  torch::Tensor c = t.to(torch::kDouble).contiguous();
  return std::vector<double>(c.data_ptr<double>(), c.data_ptr<double>() + c.numel());
}

}  // namespace

std::string CheckpointSignature(const TrainOptions& options, const Dataset& dataset, int fold) {
  return Sha256Hex(absl::StrCat(options.architecture.SerializeAsString(), "|", options.training.SerializeAsString(),
                                "|", static_cast<int>(options.noise_kind), "|", static_cast<int>(options.body_frame), "|",
                                options.frame_rate, "|", options.body, "|", dataset.fingerprint, "|", fold, "|",
                                options.parent ? options.parent->card.created_at() + options.parent->card.dataset_fingerprint()
                                               : std::string(),
                                "|", options.replay ? options.replay->fingerprint : std::string()))
      .substr(0, 15);
}

std::string CheckpointPath(const TrainOptions& options, int fold) {
  return (fs::path(options.checkpoint_dir) / (fold < 0 ? std::string("final.pt") : absl::StrCat("fold_", fold, ".pt")))
      .string();
}

absl::Status SaveCheckpoint(const std::string& path, const std::string& signature, torch::nn::Module& module,
                            torch::optim::Optimizer& optimizer, at::Generator& rng, int epoch, const TrainingHistory& history) {
  std::ostringstream bytes;
  try {
    torch::serialize::OutputArchive archive, model, optim;
    module.save(model);
    optimizer.save(optim);
    archive.write("model", model);
    archive.write("optimizer", optim);
    archive.write("epoch", torch::tensor(static_cast<int64_t>(epoch)));
    archive.write("signature", torch::tensor(static_cast<int64_t>(std::stoll(signature, nullptr, 16))));
    {
      std::lock_guard<std::mutex> lock(rng.mutex());
      archive.write("rng", rng.get_state());
    }
    archive.write("loss", torch::tensor(history.loss, torch::kDouble));
    archive.write("accuracy", torch::tensor(history.accuracy, torch::kDouble));
    archive.write("seconds", torch::tensor(history.seconds, torch::kDouble));
    archive.save_to(bytes);
  } catch (const c10::Error& e) {
    return absl::InternalError(absl::StrCat("cannot write checkpoint ", path, ": ", e.what_without_backtrace()));
  }
  return WriteFileAtomically(path, bytes.str());
}

absl::StatusOr<int> LoadCheckpoint(const std::string& path, const std::string& signature, torch::nn::Module& module,
                                   torch::optim::Optimizer& optimizer, at::Generator& rng, TrainingHistory* history) {
  if (std::error_code ec; !fs::exists(path, ec)) return 0;
  try {
    torch::serialize::InputArchive archive, model, optim;
    archive.load_from(path);
    torch::Tensor stored;
    archive.read("signature", stored);
    if (stored.item<int64_t>() != std::stoll(signature, nullptr, 16)) {
      return absl::FailedPreconditionError(
          absl::StrCat("checkpoint ", path, " was made with other options or data; delete it to start over"));
    }
    archive.read("model", model);
    archive.read("optimizer", optim);
    module.load(model);
    optimizer.load(optim);
    torch::Tensor epoch, rng_state, loss, accuracy, seconds;
    archive.read("epoch", epoch);
    archive.read("rng", rng_state);
    archive.read("loss", loss);
    archive.read("accuracy", accuracy);
    archive.read("seconds", seconds);
    {
      std::lock_guard<std::mutex> lock(rng.mutex());
      rng.set_state(rng_state);
    }
    history->loss = ToVector(loss);
    history->accuracy = ToVector(accuracy);
    history->seconds = ToVector(seconds);
    return static_cast<int>(epoch.item<int64_t>());
  } catch (const c10::Error& e) {
    return absl::DataLossError(absl::StrCat("cannot read checkpoint ", path, ": ", e.what_without_backtrace()));
  }
}

}  // namespace dtfcn

#include "model/train/fine_tune.h"

#include <algorithm>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "model/encode/encode.h"
#include "model/package/package.h"
#include "model/util/status_macros.h"

namespace dtfcn {
namespace {

// A field the caller set that the parent's architecture does not have.
absl::Status CheckArchitectureAgrees(const v1::ArchitectureConfig& asked, const v1::ArchitectureConfig& parent,
                                     const std::string& package) {
  auto differs = [&](const std::string& field, const std::string& value, const std::string& parents) {
    return absl::InvalidArgumentError(absl::StrCat("architecture.", field, " is ", value, " but the parent ", package,
                                                   " has ", parents,
                                                   "; fine-tuning keeps the parent's architecture (leave it unset)"));
  };
  if (!asked.name().empty() && asked.name() != parent.name()) return differs("name", asked.name(), parent.name());
  const std::pair<const char*, std::pair<int, int>> sizes[] = {
      {"channels", {asked.channels(), parent.channels()}},
      {"kernel_width", {asked.kernel_width(), parent.kernel_width()}},
      {"num_layers", {asked.num_layers(), parent.num_layers()}}};
  for (const auto& [field, values] : sizes) {
    if (values.first != 0 && values.first != values.second) {
      return differs(field, absl::StrCat(values.first), absl::StrCat(values.second));
    }
  }
  if (asked.bidirectional() && !parent.bidirectional()) return differs("bidirectional", "true", "false");
  if (asked.has_max_lookahead_frames() && asked.max_lookahead_frames() != parent.lookahead_frames()) {
    return differs("max_lookahead_frames", absl::StrCat(asked.max_lookahead_frames()),
                   absl::StrCat("a lookahead of ", parent.lookahead_frames(), " frames"));
  }
  if (asked.has_max_lookahead_seconds()) {
    return absl::InvalidArgumentError(absl::StrCat("architecture.max_lookahead_seconds is set; the parent ", package,
                                                   " has its lookahead (", parent.lookahead_frames(),
                                                   " frames): fine-tuning keeps it"));
  }
  return absl::OkStatus();
}

// The dataset's labels (all of them the parent's) renumbered in the parent's order.
void MapLabelsOnto(const LabelSet& parent_labels, Dataset* dataset) {
  std::vector<int> onto(dataset->labels.size());
  for (int k = 0; k < dataset->labels.size(); ++k) onto[k] = parent_labels.Find(dataset->labels.name(k));
  for (LabeledSequence& seq : dataset->sequences) {
    for (int& label : seq.labels) label = onto[label];
  }
  dataset->labels = parent_labels;
}

}  // namespace

absl::Status CheckParentFits(const v1::ModelCard& card, const std::string& package,
                             const v1::ArchitectureConfig& asked, const std::string& body,
                             const std::vector<std::string>& labels) {
  RETURN_IF_ERROR(CheckArchitectureAgrees(asked, card.architecture(), package));
  if (!body.empty() && body != card.body()) {
    return absl::InvalidArgumentError(absl::StrCat("body is '", body, "' but the parent ", package, " has '",
                                                   card.body(), "'; fine-tuning keeps the parent's body"));
  }
  for (const std::string& label : labels) {
    if (std::find(card.label_names().begin(), card.label_names().end(), label) == card.label_names().end()) {
      return absl::InvalidArgumentError(absl::StrCat("the dataset's label '", label, "' is not one of the parent ",
                                                     package, "'s (", absl::StrJoin(card.label_names(), ", "), ")"));
    }
  }
  return absl::OkStatus();
}

absl::Status AdoptParent(TrainOptions* options, Dataset* dataset) {
  if (options->init_from.empty()) {
    if (options->replay != nullptr) return absl::InvalidArgumentError("a replay dataset is for fine-tuning (init_from)");
    return absl::OkStatus();
  }
  const std::string& package = options->init_from;
  auto loaded = LoadPackage(package);
  if (!loaded.ok()) {
    return absl::Status(loaded.status().code(),
                        absl::StrCat("init_from ", package, ": ", loaded.status().message()));
  }
  auto parent = std::make_shared<const ModelBundle>(*std::move(loaded));
  const v1::ModelCard& card = parent->card;
  RETURN_IF_ERROR(CheckParentFits(card, package, options->architecture, options->body, dataset->labels.names()));
  if (options->frame_rate > 0 && !SameFrameRate(options->frame_rate, card.frame_rate())) {
    return absl::InvalidArgumentError(absl::StrCat("the training rate is ", options->frame_rate, " Hz but the parent ",
                                                   package, " runs at ", card.frame_rate(),
                                                   " Hz; fine-tuning keeps the parent's rate"));
  }
  if (card.body().empty()) {
    const std::vector<std::string> joints(card.joint_names().begin(), card.joint_names().end());
    for (const LabeledSequence& seq : dataset->sequences) {
      if (seq.motion.joint_names != joints) {
        return absl::InvalidArgumentError(absl::StrCat(
            seq.motion_path, ": its joints are not those of the parent ", package,
            " (a model of its own skeleton); fine-tune a canonical-body model to learn from other rigs"));
      }
    }
  }
  ASSIGN_OR_RETURN(const LabelSet parent_labels,
                   LabelSet::Create({card.label_names().begin(), card.label_names().end()}));
  MapLabelsOnto(parent_labels, dataset);
  if (options->replay != nullptr) {
    if (absl::Status s = CheckParentFits(card, package, {}, "", options->replay->labels.names()); !s.ok()) {
      return absl::InvalidArgumentError(absl::StrCat("replay dataset ", options->replay->name, ": ", s.message()));
    }
    auto replay = std::make_shared<Dataset>(*options->replay);
    MapLabelsOnto(parent_labels, replay.get());
    options->replay = std::move(replay);
  }
  const float dropout = options->architecture.dropout();
  options->architecture = card.architecture();
  if (dropout > 0) options->architecture.set_dropout(dropout);
  options->body = card.body();
  options->frame_rate = card.frame_rate();
  options->parent = std::move(parent);
  return absl::OkStatus();
}

v1::ParentModel ParentOf(const TrainOptions& options) {
  v1::ParentModel p;
  if (options.parent == nullptr) return p;
  const v1::ModelCard& card = options.parent->card;
  p.set_package(options.init_from);
  p.set_model_name(card.model_name());
  p.set_version(card.version());
  p.set_dataset_name(card.dataset_name());
  p.set_dataset_fingerprint(card.dataset_fingerprint());
  return p;
}

}  // namespace dtfcn

#include "model/io/dataset.h"

#include <cmath>
#include <filesystem>

#include "absl/container/flat_hash_set.h"
#include "absl/strings/str_cat.h"
#include "google/protobuf/util/json_util.h"
#include "model/io/asf_amc.h"
#include "model/io/c3d.h"
#include "model/io/gait.h"
#include "model/io/motion_file.h"
#include "model/util/file_util.h"
#include "model/util/sha256.h"
#include "model/util/status_macros.h"

namespace dtfcn {
namespace {

namespace fs = std::filesystem;

// A manifest path must stay inside the dataset folder.
absl::Status CheckRelativePath(const std::string& path, absl::string_view field, int index) {
  if (path.empty()) {
    return absl::InvalidArgumentError(absl::StrCat("manifest sequence ", index, ": ", field, " is empty"));
  }
  fs::path p(path);
  if (p.is_absolute()) {
    return absl::InvalidArgumentError(
        absl::StrCat("manifest sequence ", index, ": ", field, " '", path, "' is absolute"));
  }
  for (const fs::path& part : p) {
    if (part == "..") {
      return absl::InvalidArgumentError(absl::StrCat("manifest sequence ", index, ": ", field, " '",
                                                     path, "' leaves the dataset folder"));
    }
  }
  return absl::OkStatus();
}

}  // namespace

int64_t Dataset::num_frames() const {
  int64_t total = 0;
  for (const LabeledSequence& s : sequences) total += s.motion.num_frames;
  return total;
}

absl::StatusOr<dtfcn::v1::DatasetManifest> ReadManifest(const std::string& dir) {
  if (std::error_code ec; !fs::is_directory(dir, ec)) return absl::NotFoundError(absl::StrCat("no dataset folder ", dir));
  const std::string path = (fs::path(dir) / kManifestFileName).string();
  ASSIGN_OR_RETURN(std::string json, ReadFile(path, int64_t{64} << 20));
  return ParseManifest(json, path);
}

absl::StatusOr<dtfcn::v1::DatasetManifest> ParseManifest(const std::string& json, const std::string& path) {
  dtfcn::v1::DatasetManifest manifest;
  if (auto s = google::protobuf::util::JsonStringToMessage(json, &manifest); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": ", s.ToString()));
  }
  if (manifest.label_names().empty()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": label_names is empty"));
  }
  if (!(manifest.frame_rate() > 0) || !std::isfinite(manifest.frame_rate())) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": frame_rate must be positive"));
  }
  if (manifest.sequences().empty()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": the dataset lists no sequences"));
  }
  absl::flat_hash_set<std::string> seen;
  for (int i = 0; i < manifest.sequences_size(); ++i) {
    const auto& seq = manifest.sequences(i);
    if (absl::Status s = CheckRelativePath(seq.motion(), "motion", i); !s.ok()) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": ", s.message()));
    }
    if (!seq.labels_from_events().empty()) {
      if (seq.labels_from_events() != kGaitStepsRule) {
        return absl::InvalidArgumentError(absl::StrCat(path, ": sequences[", i, "].labels_from_events is '",
                                                       seq.labels_from_events(), "'; the known rule is '",
                                                       kGaitStepsRule, "'"));
      }
      if (!seq.labels().empty() || MotionFormatOf(seq.motion()).value_or(MotionFormat::kBvh) != MotionFormat::kC3d) {
        return absl::InvalidArgumentError(absl::StrCat(
            path, ": sequences[", i, "]: labels_from_events needs a .c3d motion and no labels file"));
      }
    } else if (absl::Status s = CheckRelativePath(seq.labels(), "labels", i); !s.ok()) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": ", s.message()));
    }
    if (!seen.insert(seq.motion()).second) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": motion file '", seq.motion(), "' is listed twice"));
    }
  }
  return manifest;
}

absl::StatusOr<std::vector<int>> GaitStepLabelsOfFile(const std::string& path, const LabelSet& labels) {
  const int left = labels.Find("left_step"), right = labels.Find("right_step");
  if (left < 0 || right < 0) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": the gait_steps rule needs labels left_step and right_step"));
  }
  ASSIGN_OR_RETURN(const C3dFile file, ReadC3dFile(path));
  return GaitStepLabels(file, path, left, right);
}

absl::StatusOr<Dataset> LoadDataset(const std::string& dir) {
  ASSIGN_OR_RETURN(dtfcn::v1::DatasetManifest manifest, ReadManifest(dir));
  Dataset dataset;
  dataset.name = manifest.name().empty() ? fs::path(dir).filename().string() : manifest.name();
  dataset.root = dir;
  dataset.frame_rate = manifest.frame_rate();
  {
    auto labels = LabelSet::Create({manifest.label_names().begin(), manifest.label_names().end()});
    if (!labels.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat(dir, "/", kManifestFileName, ": ", labels.status().message()));
    }
    if (labels->Find(kUnknownLabel) >= 0) {
      return absl::InvalidArgumentError(absl::StrCat(dir, "/", kManifestFileName, ": label '", kUnknownLabel,
                                                     "' is reserved (the server labels motion unlike the training "
                                                     "data with it); rename that label"));
    }
    if (labels->Find(kNoDataLabel) >= 0) {
      return absl::InvalidArgumentError(absl::StrCat(dir, "/", kManifestFileName, ": label '", kNoDataLabel,
                                                     "' is reserved (the server labels frames a take has no data "
                                                     "for with it); rename that label"));
    }
    dataset.labels = *std::move(labels);
  }
  for (const auto& entry : manifest.sequences()) {
    LabeledSequence seq;
    seq.motion_path = (fs::path(dir) / entry.motion()).string();
    seq.labels_path = (fs::path(dir) / entry.labels()).string();
    seq.name = fs::path(entry.motion()).stem().string();
    ASSIGN_OR_RETURN(seq.motion, ReadMotionFile(seq.motion_path));
    if (absl::Status s = ValidateMotion(seq.motion); !s.ok()) {
      return absl::InvalidArgumentError(absl::StrCat(seq.motion_path, ": ", s.message()));
    }
    if (entry.labels_from_events().empty()) {
      ASSIGN_OR_RETURN(seq.labels, ReadFrameLabelsFile(seq.labels_path, dataset.labels, seq.motion.num_frames));
    } else {
      seq.labels_path.clear();
      ASSIGN_OR_RETURN(seq.labels, GaitStepLabelsOfFile(seq.motion_path, dataset.labels));
    }
    dataset.sequences.push_back(std::move(seq));
  }
  ASSIGN_OR_RETURN(dataset.fingerprint, DatasetFingerprint(dir, manifest));
  return dataset;
}

absl::StatusOr<std::string> DatasetFingerprint(const std::string& dir,
                                               const dtfcn::v1::DatasetManifest& manifest) {
  Sha256 hash;
  auto add = [&](const std::string& relative) -> absl::Status {
    ASSIGN_OR_RETURN(std::string contents, ReadFile((fs::path(dir) / relative).string()));
    hash.Update(relative);
    hash.Update(absl::string_view("\0", 1));
    hash.Update(absl::StrCat(contents.size()));
    hash.Update(absl::string_view("\0", 1));
    hash.Update(contents);
    return absl::OkStatus();
  };
  RETURN_IF_ERROR(add(kManifestFileName));
  for (const auto& seq : manifest.sequences()) {
    RETURN_IF_ERROR(add(seq.motion()));
    if (!seq.labels().empty()) RETURN_IF_ERROR(add(seq.labels()));
    // An AMC take's positions are its skeleton's too.
    if (MotionFormatOf(seq.motion()).value_or(MotionFormat::kBvh) == MotionFormat::kAmc) {
      ASSIGN_OR_RETURN(const std::string asf, FindAsfFor((fs::path(dir) / seq.motion()).string()));
      RETURN_IF_ERROR(add(fs::relative(asf, dir).string()));
    }
  }
  return hash.HexDigest();
}

absl::Status WriteManifest(const std::string& dir, const dtfcn::v1::DatasetManifest& manifest) {
  std::string json;
  google::protobuf::util::JsonPrintOptions options;
  options.add_whitespace = true;
  options.preserve_proto_field_names = true;
  if (auto s = google::protobuf::util::MessageToJsonString(manifest, &json, options); !s.ok()) {
    return absl::InternalError(absl::StrCat("cannot serialise manifest: ", s.ToString()));
  }
  return WriteFileAtomically((fs::path(dir) / kManifestFileName).string(), json);
}

absl::Status CheckOneSkeleton(const Dataset& dataset) {
  for (const LabeledSequence& seq : dataset.sequences) {
    if (seq.motion.joint_names != dataset.sequences.front().motion.joint_names) {
      return absl::InvalidArgumentError(absl::StrCat(
          seq.motion_path, ": skeleton differs from that of ", dataset.sequences.front().motion_path,
          " (a model of the dataset's own joints needs one skeleton; the canonical body, --body canonical, "
          "takes any rigs)"));
    }
  }
  return absl::OkStatus();
}

}  // namespace dtfcn

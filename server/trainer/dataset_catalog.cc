#include "server/trainer/dataset_catalog.h"

#include <chrono>
#include <filesystem>
#include <iostream>
#include <optional>

#include "absl/strings/str_cat.h"
#include "google/protobuf/util/json_util.h"
#include "model/io/dataset.h"
#include "model/util/file_util.h"
#include "model/util/log_line.h"
#include "model/util/status_macros.h"
#include "server/trainer/job_runner.h"

namespace dtfcn::server {
namespace {

namespace fs = std::filesystem;

struct ManifestStamp {
  int64_t size = -1, mtime_ns = -1;
  bool operator==(const ManifestStamp&) const = default;
};

absl::StatusOr<ManifestStamp> StampOf(const fs::path& dir) {
  const fs::path manifest = dir / kManifestFileName;
  std::error_code ec;
  const auto size = fs::file_size(manifest, ec);
  if (ec) return absl::NotFoundError(absl::StrCat("no ", kManifestFileName, " in ", dir.string()));
  const auto mtime = fs::last_write_time(manifest, ec);
  if (ec) return absl::NotFoundError(absl::StrCat("cannot stat ", manifest.string(), ": ", ec.message()));
  return ManifestStamp{static_cast<int64_t>(size),
                       std::chrono::duration_cast<std::chrono::nanoseconds>(mtime.time_since_epoch()).count()};
}

ManifestStamp StampOf(const v1::DatasetSummaryRecord& r) { return {r.manifest_size(), r.manifest_mtime_ns()}; }

v1::DatasetSummaryRecord Stamped(const v1::Dataset& summary, const ManifestStamp& stamp) {
  v1::DatasetSummaryRecord record;
  *record.mutable_dataset() = summary;
  record.set_manifest_size(stamp.size);
  record.set_manifest_mtime_ns(stamp.mtime_ns);
  return record;
}

// The summary file of `dir` if it reads and matches `stamp`.
std::optional<v1::DatasetSummaryRecord> ReadSummary(const fs::path& dir, const ManifestStamp& stamp) {
  const absl::StatusOr<std::string> json = ReadFile((dir / kDatasetSummaryFile).string());
  if (!json.ok()) return std::nullopt;
  v1::DatasetSummaryRecord record;
  if (!google::protobuf::util::JsonStringToMessage(*json, &record).ok() || !(StampOf(record) == stamp)) {
    return std::nullopt;
  }
  return record;
}

}  // namespace

absl::Status WriteDatasetSummary(const std::string& dir, const v1::Dataset& summary) {
  ASSIGN_OR_RETURN(const ManifestStamp stamp, StampOf(dir));
  std::string json;
  (void)google::protobuf::util::MessageToJsonString(Stamped(summary, stamp), &json);
  return WriteFileAtomically((fs::path(dir) / kDatasetSummaryFile).string(), json);
}

absl::StatusOr<v1::Dataset> DatasetCatalog::Summary(const std::string& name) {
  RETURN_IF_ERROR(CheckFolderName("spec.dataset", name));
  const fs::path dir = fs::path(data_root_) / name;
  absl::StatusOr<ManifestStamp> stamp = StampOf(dir);
  if (!stamp.ok()) return absl::NotFoundError(absl::StrCat("no dataset '", name, "' under the trainer's data root"));
  std::error_code ec;
  const bool linked = fs::is_symlink(dir, ec);  // never trusted from a summary: the load below refuses it
  if (!linked) {
    absl::MutexLock lock(&mu_);
    if (auto it = known_.find(name); it != known_.end() && StampOf(it->second) == *stamp) return it->second.dataset();
  }
  std::optional<v1::DatasetSummaryRecord> record;
  if (!linked) record = ReadSummary(dir, *stamp);
  if (!record.has_value()) {
    // Parsed, checked (symlinks included) and hashed once; the summary then stands for it.
    ASSIGN_OR_RETURN(const Dataset dataset, LoadDatasetUnderRoot(data_root_, name));
    {
      absl::MutexLock lock(&mu_);
      ++loads_;
    }
    const v1::Dataset summary = DatasetSummary(name, dataset);
    if (absl::Status s = WriteDatasetSummary(dir.string(), summary); !s.ok()) {
      LogLine(std::cerr, absl::StrCat("dtfcn-trainer: dataset ", name, ": summary kept in memory only: ", s.message()));
    }
    record = Stamped(summary, *stamp);
  }
  record->mutable_dataset()->set_name(name);  // the folder's name, whatever was recorded
  absl::MutexLock lock(&mu_);
  known_[name] = *record;
  return record->dataset();
}

std::vector<v1::Dataset> DatasetCatalog::List() {
  std::vector<v1::Dataset> out;
  for (const std::string& name : SubfolderNames(data_root_)) {
    if (name.starts_with(".")) continue;  // uploads in progress, trainer state
    std::error_code ec;
    if (!fs::exists(fs::path(data_root_) / name / kManifestFileName, ec)) continue;
    absl::StatusOr<v1::Dataset> summary = Summary(name);
    if (!summary.ok()) {
      LogLine(std::cerr, absl::StrCat("dtfcn-trainer: skipping dataset ", name, ": ", summary.status().message()));
      continue;
    }
    out.push_back(*std::move(summary));
  }
  return out;
}

int DatasetCatalog::loads() const {
  absl::MutexLock lock(&mu_);
  return loads_;
}

}  // namespace dtfcn::server

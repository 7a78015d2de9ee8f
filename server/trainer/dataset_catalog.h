// What the trainer knows of the datasets under its data root without
// reading them: each dataset's figures (v1::Dataset: takes, frames, labels,
// joints, rate, fingerprint), kept in memory and in a summary file beside
// its manifest (DatasetSummaryRecord), trusted while the manifest keeps its
// size and modification time. A dataset is parsed and hashed once: when its
// upload commits, or the first time it is asked for after being placed by hand.
#ifndef DTFCN_SERVER_TRAINER_DATASET_CATALOG_H_
#define DTFCN_SERVER_TRAINER_DATASET_CATALOG_H_

#include <map>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "dtfcn/v1/trainer.pb.h"

namespace dtfcn::server {

// The summary file in a dataset folder.
inline constexpr char kDatasetSummaryFile[] = ".dtfcn-summary.json";

// Writes `summary` for the dataset folder `dir`, stamped with its manifest's
// size and modification time.
absl::Status WriteDatasetSummary(const std::string& dir, const v1::Dataset& summary);

class DatasetCatalog {
 public:
  explicit DatasetCatalog(std::string data_root) : data_root_(std::move(data_root)) {}

  // The figures of dataset `name`. From memory or the summary file while the
  // manifest is unchanged; else the dataset is loaded (LoadDatasetUnderRoot:
  // NOT_FOUND, PERMISSION_DENIED, INVALID_ARGUMENT naming the file) and its
  // summary written (a read-only data root keeps it in memory only).
  absl::StatusOr<v1::Dataset> Summary(const std::string& name) ABSL_LOCKS_EXCLUDED(mu_);

  // Every visible folder with a manifest, by name; a dataset that does not
  // load is logged and left out.
  std::vector<v1::Dataset> List() ABSL_LOCKS_EXCLUDED(mu_);

  // Loads of whole datasets this catalog has made (for tests and the log).
  int loads() const ABSL_LOCKS_EXCLUDED(mu_);

 private:
  const std::string data_root_;
  mutable absl::Mutex mu_;
  std::map<std::string, v1::DatasetSummaryRecord> known_ ABSL_GUARDED_BY(mu_);
  int loads_ ABSL_GUARDED_BY(mu_) = 0;
};

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_TRAINER_DATASET_CATALOG_H_

// The model repository: every model under a base folder, each with numbered
// version folders (<base>/<name>/<version>/, see model/package). A poller
// loads the versions the policy asks for in the background, warms each up
// before it takes traffic, and swaps atomically; requests hold a version
// through a shared_ptr, so a version that is unloaded stays alive until its
// last request ends. A version that fails to load is reported and never
// replaces a working one; a serving version is dropped only once a version
// the policy prefers is ready (or its folder is gone).
#ifndef DTFCN_MODEL_REPOSITORY_REPOSITORY_H_
#define DTFCN_MODEL_REPOSITORY_REPOSITORY_H_

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "model/package/servable.h"
#include "model/stream/stream_engine.h"

namespace dtfcn {

// One loaded, warmed-up model version.
struct ServedVersion {
  std::string name;
  int64_t version = 0;
  std::string path;
  std::unique_ptr<Servable> servable;
  // Set for architectures that stream exactly (dtfcn); null otherwise.
  std::shared_ptr<const StreamingModel> streaming;
  double load_seconds = 0;
};

// No unloading state: an unwanted version leaves the list at once; requests
// holding it finish on it.
enum class VersionState { kLoading, kReady, kError };
const char* VersionStateName(VersionState state);

struct VersionStatus {
  int64_t version = 0;
  VersionState state = VersionState::kLoading;
  std::string reason;  // the load error, for kError
};

struct ModelStatus {
  std::string name;
  std::vector<VersionStatus> versions;  // ascending
};

struct VersionPolicy {
  enum class Kind { kLatest, kAll, kSpecific };
  Kind kind = Kind::kLatest;
  int latest = 1;                  // kLatest: how many of the newest versions
  std::vector<int64_t> specific;   // kSpecific: exactly these
};
// "latest", "latest:N", "all", "specific:3,5".
absl::StatusOr<VersionPolicy> ParseVersionPolicy(const std::string& text);

struct RepositoryOptions {
  std::string base_path;
  // Seconds between polls; 0 polls once at Create (deterministic tests).
  double poll_seconds = 5;
  VersionPolicy policy;
  // Loads one version folder; the default loads the package, builds the
  // Servable (and the streaming model) and runs a warm-up forward.
  std::function<absl::StatusOr<std::shared_ptr<ServedVersion>>(const std::string& name, int64_t version,
                                                               const std::string& path)>
      loader;
  // Called after every load attempt (metrics, logs).
  std::function<void(const std::string& name, int64_t version, const absl::Status& status, double seconds)>
      on_load;
  std::function<void(const std::string& name, int64_t version)> on_unload;
};

class ModelRepository {
 public:
  // NOT_FOUND if base_path does not exist (not "no models"). Polls once
  // before returning, so versions present at start are loaded (or failed) already.
  static absl::StatusOr<std::unique_ptr<ModelRepository>> Create(RepositoryOptions options);
  ~ModelRepository();

  // A ready version: `version` 0 = the newest ready one. `name` empty = the
  // only model, if there is exactly one. NOT_FOUND for an unknown model or
  // version; FAILED_PRECONDITION when the model has no ready version yet.
  absl::StatusOr<std::shared_ptr<const ServedVersion>> Get(const std::string& name, int64_t version) const;

  std::vector<ModelStatus> List() const;
  // True once at least one version of any model is ready.
  bool AnyReady() const;

  // One scan of the base folder with the loads and unloads it implies, in
  // the calling thread. The poller calls it; tests may too.
  absl::Status PollOnce();

 private:
  explicit ModelRepository(RepositoryOptions options);
  void PollLoop();

  // PollOnce's phases: scan the folders, load what the policy aspires to,
  // unload what it no longer wants.
  using OnDisk = std::map<std::string, std::vector<int64_t>>;  // model -> its version folders
  absl::StatusOr<OnDisk> ScanRepository() const;
  void LoadVersion(const std::string& name, int64_t version) ABSL_EXCLUSIVE_LOCKS_REQUIRED(poll_mu_);
  void UnloadUnwanted(const OnDisk& on_disk) ABSL_EXCLUSIVE_LOCKS_REQUIRED(poll_mu_);

  struct VersionEntry {
    VersionStatus status;
    std::shared_ptr<const ServedVersion> served;  // set when ready
    std::string fingerprint;  // of the folder when last tried, to retry only after a change
  };

  RepositoryOptions options_;
  absl::Mutex poll_mu_ ABSL_ACQUIRED_BEFORE(mu_);  // serialises PollOnce (poller thread vs. tests)
  mutable absl::Mutex mu_;  // guards models_ and stop_
  std::map<std::string, std::map<int64_t, VersionEntry>> models_ ABSL_GUARDED_BY(mu_);
  bool stop_ ABSL_GUARDED_BY(mu_) = false;
  std::thread poller_;
};

// The default loader (see RepositoryOptions::loader).
absl::StatusOr<std::shared_ptr<ServedVersion>> LoadServedVersion(const std::string& name, int64_t version,
                                                                 const std::string& path);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_REPOSITORY_REPOSITORY_H_

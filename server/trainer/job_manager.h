// The trainer's jobs: submission, a bounded set of worker threads running
// them in submission order, cancellation, watchers, and recovery after a
// restart (queued jobs stay queued; a running one resumes from its last
// epoch checkpoint). gRPC-free; TrainerService puts it on the wire.
#ifndef DTFCN_SERVER_TRAINER_JOB_MANAGER_H_
#define DTFCN_SERVER_TRAINER_JOB_MANAGER_H_

#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "dtfcn/v1/trainer.pb.h"
#include "prometheus/counter.h"
#include "prometheus/family.h"
#include "prometheus/gauge.h"
#include "prometheus/histogram.h"
#include "prometheus/registry.h"
#include "server/trainer/job_store.h"

namespace dtfcn::server {

struct JobManagerOptions {
  std::string data_root;         // datasets: <data_root>/<name>/manifest.json
  std::string model_repository;  // published versions: <repo>/<model>/<version>/
  std::string state_dir;         // jobs.db and checkpoints/<job>/
  int max_concurrent_jobs = 1;
  int threads = 2;  // LibTorch threads shared by the running jobs
};

class JobManager {
 public:
  // Opens the store under state_dir, requeues unfinished jobs and starts the
  // workers. `registry` (may be null) receives the trainer's metrics.
  static absl::StatusOr<std::unique_ptr<JobManager>> Create(const JobManagerOptions& options,
                                                            prometheus::Registry* registry);
  // Stops the workers: running jobs are interrupted at their next epoch and
  // stay unfinished in the store, to resume at the next start.
  ~JobManager();

  absl::StatusOr<v1::Job> Submit(v1::JobSpec spec);
  absl::StatusOr<v1::Job> Get(const std::string& id);
  absl::StatusOr<std::vector<v1::Job>> List(v1::Job::State state);
  // A queued job ends at once; a running one at the end of its current epoch.
  absl::StatusOr<v1::Job> Cancel(const std::string& id);
  absl::StatusOr<std::vector<std::string>> Log(const std::string& id);
  // Datasets under the data root (each loaded, so its figures are right).
  std::vector<v1::Dataset> ListDatasets();

  // `on_event` gets the job's current state at once, then every change; it is
  // called under the manager's lock, so it must not block or call back in.
  // After Unsubscribe() returns it is never called again.
  absl::StatusOr<int> Subscribe(const std::string& id, std::function<void(const v1::JobEvent&)> on_event);
  void Unsubscribe(int token);

  static bool Finished(v1::Job::State s) {
    return s == v1::Job::SUCCEEDED || s == v1::Job::FAILED || s == v1::Job::CANCELLED;
  }

 private:
  struct Watcher {
    std::string job_id;
    std::function<void(const v1::JobEvent&)> on_event;
  };
  struct Metrics {
    prometheus::Family<prometheus::Gauge>* jobs = nullptr;
    prometheus::Family<prometheus::Counter>* jobs_finished = nullptr;
    prometheus::Histogram* epoch_seconds = nullptr;
    prometheus::Counter* folds_completed = nullptr;
    prometheus::Family<prometheus::Counter>* publish_decisions = nullptr;
    prometheus::Family<prometheus::Gauge>* published_version = nullptr;
  };

  JobManager(JobManagerOptions options, std::unique_ptr<JobStore> store);
  void Work();
  void RunOne(v1::Job job);
  // Stores `job`, logs `message` and tells its watchers. Caller holds mu_.
  void Record(const v1::Job& job, const std::string& message) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void CountStates() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void CountFinished(v1::Job::State state) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  const JobManagerOptions options_;
  std::unique_ptr<JobStore> store_;
  Metrics metrics_;
  absl::Mutex mu_;
  std::deque<std::string> queue_ ABSL_GUARDED_BY(mu_);
  std::map<std::string, v1::Job> live_ ABSL_GUARDED_BY(mu_);  // queued and running jobs
  std::map<std::string, bool> cancel_ ABSL_GUARDED_BY(mu_);   // running job -> cancel asked
  std::map<int, Watcher> watchers_ ABSL_GUARDED_BY(mu_);
  int next_token_ ABSL_GUARDED_BY(mu_) = 1;
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  std::vector<std::thread> workers_;
};

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_TRAINER_JOB_MANAGER_H_

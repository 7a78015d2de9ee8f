// The trainer's jobs: submission, a bounded set of worker threads running
// them in submission order, cancellation, watchers, and recovery after a
// restart (queued jobs stay queued; a running one resumes from its last
// epoch checkpoint). gRPC-free; TrainerService puts it on the wire.
#ifndef DTFCN_SERVER_TRAINER_JOB_MANAGER_H_
#define DTFCN_SERVER_TRAINER_JOB_MANAGER_H_

#include <atomic>
#include <deque>
#include <functional>
#include <map>
#include <mutex>
#include <memory>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "dtfcn/v1/trainer.pb.h"
#include "prometheus/counter.h"
#include "prometheus/family.h"
#include "prometheus/gauge.h"
#include "prometheus/histogram.h"
#include "prometheus/registry.h"
#include "server/trainer/dataset_catalog.h"
#include "server/trainer/job_store.h"

namespace dtfcn {
struct EpochReport;  // model/train/train.h
}

namespace dtfcn::server {

struct JobManagerOptions {
  std::string data_root;         // datasets: <data_root>/<name>/manifest.json
  std::string model_repository;  // published versions: <repo>/<model>/<version>/
  std::string state_dir;         // jobs.db and checkpoints/<job>/
  int max_concurrent_jobs = 1;
  int threads = 2;  // LibTorch threads shared by the running jobs
  int64_t max_model_parameters = 0;  // largest model a job may ask for (0 = no limit)
};

// Threading: every change is made in memory under mu_ and queued; Publish()
// then writes it to the store, logs it and tells its watchers outside mu_,
// one publisher at a time, so changes reach disk and watchers in the order
// they were made. mu_ is never held across a disk write or a callback; the
// publisher's publish_mu_ is (it orders publication and guards nothing a
// caller waits on), and so is a watcher's own mu while its callback runs.
class JobManager {
 public:
  // Opens the store under state_dir, requeues unfinished jobs and starts the
  // workers. `registry` (may be null) receives the trainer's metrics.
  static absl::StatusOr<std::unique_ptr<JobManager>> Create(const JobManagerOptions& options,
                                                            prometheus::Registry* registry);
  ~JobManager();  // Stop()

  // Starts stopping without waiting: later calls (Submit, Subscribe) get
  // UNAVAILABLE, a running job stops before its next batch (it stays
  // unfinished in the store, to resume from its last epoch checkpoint at the
  // next start), and every watcher's on_stop runs now.
  void BeginStop();
  // BeginStop(), then waits for the workers and records what they left.
  void Stop();

  absl::StatusOr<v1::Job> Submit(v1::JobSpec spec);
  absl::StatusOr<v1::Job> Get(const std::string& id);
  absl::StatusOr<std::vector<v1::Job>> List(v1::Job::State state);
  // A queued job ends at once; a running one before its next batch.
  // FAILED_PRECONDITION once a job has ended or is publishing its version
  // (publication is the commit point: a job that published succeeded).
  absl::StatusOr<v1::Job> Cancel(const std::string& id);
  absl::StatusOr<std::vector<std::string>> Log(const std::string& id);
  // Datasets under the data root, from their summaries (dataset_catalog.h).
  std::vector<v1::Dataset> ListDatasets();

  // `on_event` gets the job's current state first, then every change, in
  // order; `on_stop` runs once if the manager stops first. Both run on the
  // publishing thread with no lock of the manager held; they must not block.
  // After Unsubscribe() returns neither is called again.
  absl::StatusOr<int> Subscribe(const std::string& id, std::function<void(const v1::JobEvent&)> on_event,
                                std::function<void()> on_stop);
  void Unsubscribe(int token);

  static bool Finished(v1::Job::State s) {
    return s == v1::Job::SUCCEEDED || s == v1::Job::FAILED || s == v1::Job::CANCELLED;
  }

 private:
  struct Watcher {
    std::string job_id;
    uint64_t from_seq = 0;  // changes queued before it subscribed are in its first event
    std::function<void(const v1::JobEvent&)> on_event;
    std::function<void()> on_stop;
    absl::Mutex mu;  // held while a callback runs, so that Unsubscribe() waits for it
    bool active ABSL_GUARDED_BY(mu) = true;
  };
  // A change made in memory, waiting to be persisted and announced.
  struct Change {
    uint64_t seq = 0;
    bool persist = true;  // false: only the first event of one new watcher
    int target = 0;       // that watcher's token; 0 = every watcher of the job
    v1::Job job;
    std::string message;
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
  // RunOne's hooks: an epoch ended (false: stop the job), a fold ended.
  // `started` and `epochs_done` are the run's, for the ETA.
  bool OnEpoch(const std::string& id, const EpochReport& r, absl::Time started, int* epochs_done)
      ABSL_LOCKS_EXCLUDED(mu_);
  void OnFoldDone(const std::string& id, const v1::Job& updated) ABSL_LOCKS_EXCLUDED(mu_);
  // Ends a job's run in memory: its final state, or queued again when the
  // manager stops. True if the job ended.
  bool FinishRun(const std::string& id, const v1::Job& job, const absl::Status& status) ABSL_LOCKS_EXCLUDED(mu_);
  // JobHooks::may_publish of a running job: false if a cancel came, else
  // marks it publishing (Cancel refuses from then on).
  bool MayPublish(const std::string& id) ABSL_LOCKS_EXCLUDED(mu_);
  // Queues `job` with `message` for the store, the log and its watchers.
  void Record(const v1::Job& job, std::string message) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Persists and announces every queued change, in order.
  void Publish() ABSL_LOCKS_EXCLUDED(mu_, publish_mu_);
  // The newest state of a job held in memory (live or not yet persisted).
  const v1::Job* FindInMemory(const std::string& id) const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void CountStates() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void CountFinished(v1::Job::State state) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  const JobManagerOptions options_;
  std::unique_ptr<JobStore> store_;
  DatasetCatalog datasets_;
  Metrics metrics_;
  absl::Mutex publish_mu_ ABSL_ACQUIRED_BEFORE(mu_);  // one Publish() at a time, so changes stay in order
  absl::Mutex mu_;  // guards the job state below
  std::deque<std::string> queue_ ABSL_GUARDED_BY(mu_);
  std::map<std::string, v1::Job> live_ ABSL_GUARDED_BY(mu_);  // queued and running jobs
  std::map<std::string, bool> cancel_ ABSL_GUARDED_BY(mu_);   // running job -> cancel asked
  // Running job -> its training's interrupt flag (raised by Cancel and BeginStop).
  std::map<std::string, std::shared_ptr<std::atomic<bool>>> interrupt_ ABSL_GUARDED_BY(mu_);
  std::set<std::string> publishing_ ABSL_GUARDED_BY(mu_);  // running jobs past their commit point
  std::deque<Change> changes_ ABSL_GUARDED_BY(mu_);           // front() may be being published
  uint64_t next_seq_ ABSL_GUARDED_BY(mu_) = 1;
  std::map<int, std::shared_ptr<Watcher>> watchers_ ABSL_GUARDED_BY(mu_);
  int next_token_ ABSL_GUARDED_BY(mu_) = 1;
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  std::vector<std::thread> workers_;
  std::once_flag stop_begun_, stopped_;
};

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_TRAINER_JOB_MANAGER_H_

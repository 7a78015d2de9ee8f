#include "server/trainer/job_manager.h"

#include <filesystem>
#include <iostream>
#include <optional>
#include <random>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "model/io/dataset.h"
#include "model/util/file_util.h"
#include "model/util/log_line.h"
#include "model/util/clock.h"
#include "model/util/status_macros.h"
#include "server/common/status_util.h"
#include "server/trainer/job_runner.h"

namespace dtfcn::server {
namespace {

namespace fs = std::filesystem;

// Sortable and unique enough for one trainer: time of submission plus 24 random bits
// (a generator per thread: submissions arrive on several).
std::string NewJobId() {
  thread_local std::mt19937 rng(std::random_device{}());
  return absl::StrFormat("job-%s-%06x", absl::FormatTime("%Y%m%d-%H%M%S", absl::Now(), absl::UTCTimeZone()),
                         rng() & 0xffffff);
}

absl::Status Stopping() { return absl::UnavailableError("the trainer is shutting down"); }

std::string StateName(v1::Job::State s) { return v1::Job::State_Name(s); }

}  // namespace

absl::StatusOr<std::unique_ptr<JobManager>> JobManager::Create(const JobManagerOptions& options,
                                                               prometheus::Registry* registry) {
  if (options.data_root.empty() || options.model_repository.empty() || options.state_dir.empty()) {
    return absl::InvalidArgumentError("the trainer needs a data root, a model repository and a state folder");
  }
  std::error_code ec;
  fs::create_directories(fs::path(options.state_dir) / "checkpoints", ec);
  if (ec) return absl::UnavailableError(absl::StrCat("cannot create ", options.state_dir, ": ", ec.message()));
  ASSIGN_OR_RETURN(std::unique_ptr<JobStore> store, JobStore::Open((fs::path(options.state_dir) / "jobs.db").string()));
  std::unique_ptr<JobManager> m(new JobManager(options, std::move(store)));
  if (registry != nullptr) {
    m->metrics_.jobs =
        &prometheus::BuildGauge().Name("dtfcn_trainer_jobs").Help("Queued and running jobs.").Register(*registry);
    m->metrics_.jobs_finished = &prometheus::BuildCounter()
                                     .Name("dtfcn_trainer_jobs_finished_total")
                                     .Help("Jobs ended, by final state (SUCCEEDED, FAILED, CANCELLED).")
                                     .Register(*registry);
    m->metrics_.epoch_seconds =
        &prometheus::BuildHistogram()
             .Name("dtfcn_trainer_epoch_duration_seconds")
             .Help("Wall time of one training epoch.")
             .Register(*registry)
             .Add({}, prometheus::Histogram::BucketBoundaries{0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30, 60});
    m->metrics_.folds_completed = &prometheus::BuildCounter()
                                       .Name("dtfcn_trainer_folds_completed_total")
                                       .Help("Cross-validation folds finished.")
                                       .Register(*registry)
                                       .Add({});
    m->metrics_.publish_decisions = &prometheus::BuildCounter()
                                         .Name("dtfcn_trainer_publish_decisions_total")
                                         .Help("Publish decisions of finished jobs (published or skipped).")
                                         .Register(*registry);
    m->metrics_.published_version = &prometheus::BuildGauge()
                                         .Name("dtfcn_trainer_published_version")
                                         .Help("Last version this trainer published, per model.")
                                         .Register(*registry);
  }
  // Recovery: what was queued stays queued; what was running runs again from its checkpoints.
  ASSIGN_OR_RETURN(std::vector<v1::Job> jobs, m->store_->List(v1::Job::STATE_UNSPECIFIED));
  {
    absl::MutexLock lock(&m->mu_);
    for (v1::Job& job : jobs) {
      if (Finished(job.state())) continue;
      const bool was_running = job.state() == v1::Job::RUNNING;
      job.set_state(v1::Job::QUEUED);
      m->live_[job.id()] = job;
      m->queue_.push_back(job.id());
      if (was_running) m->Record(job, "requeued after a restart; resumes from its last checkpoint");
    }
    m->CountStates();
  }
  m->Publish();
  const int workers = std::max(options.max_concurrent_jobs, 1);
  for (int i = 0; i < workers; ++i) m->workers_.emplace_back([p = m.get()] { p->Work(); });
  return m;
}

JobManager::JobManager(JobManagerOptions options, std::unique_ptr<JobStore> store)
    : options_(std::move(options)), store_(std::move(store)), datasets_(options_.data_root) {}

JobManager::~JobManager() { Stop(); }

void JobManager::BeginStop() {
  std::call_once(stop_begun_, [this] {
    std::vector<std::shared_ptr<Watcher>> watchers;
    {
      absl::MutexLock lock(&mu_);
      stopping_ = true;
      for (const auto& [id, interrupt] : interrupt_) interrupt->store(true);
      for (const auto& [token, watcher] : watchers_) watchers.push_back(watcher);
    }
    // Watches end now, not after the running job has stopped: the drain
    // deadline bounds the whole shutdown.
    for (const std::shared_ptr<Watcher>& w : watchers) {
      absl::MutexLock lock(&w->mu);
      if (w->active && w->on_stop) w->on_stop();
      w->active = false;
    }
  });
}

void JobManager::Stop() {
  BeginStop();
  std::call_once(stopped_, [this] {
    for (std::thread& w : workers_) w.join();  // a running job records its interruption first
    Publish();
  });
}


absl::StatusOr<v1::Job> JobManager::Submit(v1::JobSpec spec) {
  RETURN_IF_ERROR(CompleteJobSpec(options_.data_root, &spec));
  // The dataset's summary: a broken dataset is an immediate INVALID_ARGUMENT
  // naming the file (the first time it is loaded); the job loads it once more to train.
  ASSIGN_OR_RETURN(const v1::Dataset dataset, datasets_.Summary(spec.dataset()));
  if (dataset.num_sequences() < spec.training().folds()) {
    return absl::InvalidArgumentError(absl::StrCat("dataset '", spec.dataset(), "' has ", dataset.num_sequences(),
                                                   " sequences, fewer than spec.training.folds = ",
                                                   spec.training().folds()));
  }
  RETURN_IF_ERROR(CheckParent(options_.model_repository, spec,
                              {dataset.label_names().begin(), dataset.label_names().end()}));
  RETURN_IF_ERROR(CheckModelBudget(options_.model_repository, spec, dataset.num_joints(), dataset.label_names_size(),
                                   options_.max_model_parameters));
  v1::Job job;
  job.set_id(NewJobId());
  *job.mutable_spec() = std::move(spec);
  job.set_state(v1::Job::QUEUED);
  job.set_created_at(NowRfc3339());
  job.set_dataset_fingerprint(dataset.fingerprint());
  job.mutable_progress()->set_folds(job.spec().training().folds());
  job.mutable_progress()->set_epochs(job.spec().training().epochs());
  {
    absl::MutexLock lock(&mu_);
    if (stopping_) return Stopping();
  }
  RETURN_IF_ERROR(store_->Insert(job));
  {
    absl::MutexLock lock(&mu_);
    live_[job.id()] = job;
    queue_.push_back(job.id());
    Record(job, absl::StrCat("queued: ", job.spec().architecture().name(), " on ", job.spec().dataset(), ", ",
                             job.spec().training().folds(), " folds x ", job.spec().training().epochs(), " epochs"));
    CountStates();
  }
  Publish();
  return job;
}

const v1::Job* JobManager::FindInMemory(const std::string& id) const {
  if (auto it = live_.find(id); it != live_.end()) return &it->second;
  for (auto it = changes_.rbegin(); it != changes_.rend(); ++it) {
    if (it->persist && it->job.id() == id) return &it->job;
  }
  return nullptr;
}

absl::StatusOr<v1::Job> JobManager::Get(const std::string& id) {
  {
    absl::MutexLock lock(&mu_);
    if (const v1::Job* job = FindInMemory(id); job != nullptr) return *job;
  }
  return store_->Get(id);  // a job that ended and is persisted never changes again
}

absl::StatusOr<std::vector<v1::Job>> JobManager::List(v1::Job::State state) {
  ASSIGN_OR_RETURN(std::vector<v1::Job> stored, store_->List(v1::Job::STATE_UNSPECIFIED));
  std::vector<v1::Job> jobs;
  absl::MutexLock lock(&mu_);
  for (v1::Job& job : stored) {
    // A change not persisted yet is newer than the store's row.
    if (const v1::Job* newer = FindInMemory(job.id()); newer != nullptr) job = *newer;
    if (state == v1::Job::STATE_UNSPECIFIED || job.state() == state) jobs.push_back(std::move(job));
  }
  return jobs;
}

absl::StatusOr<std::vector<std::string>> JobManager::Log(const std::string& id) {
  RETURN_IF_ERROR(Get(id).status());
  return store_->Log(id);
}

absl::StatusOr<v1::Job> JobManager::Cancel(const std::string& id) {
  v1::Job ended;
  {
    absl::MutexLock lock(&mu_);
    auto it = live_.find(id);
    if (it != live_.end() && it->second.state() == v1::Job::RUNNING) {
      if (publishing_.contains(id)) {
        return absl::FailedPreconditionError(absl::StrCat(
            "job ", id, " is publishing its version; a cancel can no longer stop it (it will succeed)"));
      }
      cancel_[id] = true;  // the worker ends it before its next batch
      if (auto flag = interrupt_.find(id); flag != interrupt_.end()) flag->second->store(true);
      return it->second;
    }
    if (it != live_.end()) {
      std::erase(queue_, id);
      v1::Job& job = it->second;
      job.set_state(v1::Job::CANCELLED);
      job.set_finished_at(NowRfc3339());
      ended = job;
      live_.erase(it);
      Record(ended, "cancelled before it started");
      CountStates();
      CountFinished(ended.state());
    } else if (const v1::Job* job = FindInMemory(id); job != nullptr) {
      ended = *job;  // ended, not persisted yet
    }
  }
  if (ended.id().empty()) {
    ASSIGN_OR_RETURN(ended, store_->Get(id));
  } else {
    Publish();
  }
  if (ended.state() == v1::Job::CANCELLED) return ended;
  return absl::FailedPreconditionError(absl::StrCat("job ", id, " has ended already (", StateName(ended.state()), ")"));
}

std::vector<v1::Dataset> JobManager::ListDatasets() { return datasets_.List(); }

absl::StatusOr<int> JobManager::Subscribe(const std::string& id, std::function<void(const v1::JobEvent&)> on_event,
                                          std::function<void()> on_stop) {
  auto watcher = std::make_shared<Watcher>();
  watcher->job_id = id;
  watcher->on_event = std::move(on_event);
  watcher->on_stop = std::move(on_stop);
  std::optional<v1::Job> stored;
  while (true) {
    int token = 0;
    {
      absl::MutexLock lock(&mu_);
      if (stopping_) return Stopping();
      const v1::Job* job = FindInMemory(id);
      if (job == nullptr && stored.has_value()) job = &*stored;
      if (job != nullptr) {
        // The first event goes through the queue too, so that it reaches the
        // watcher after the changes it already contains, and before later ones.
        token = next_token_++;
        watcher->from_seq = next_seq_;
        watchers_[token] = watcher;
        Change first{.seq = next_seq_++, .persist = false, .target = token, .job = *job};
        first.message = absl::StrCat("job ", id, " is ", StateName(job->state()));
        changes_.push_back(std::move(first));
      }
    }
    if (token > 0) {
      Publish();
      return token;
    }
    // Not in memory: ended and persisted (it cannot change again), or unknown.
    ASSIGN_OR_RETURN(stored, store_->Get(id));
  }
}

void JobManager::Unsubscribe(int token) {
  std::shared_ptr<Watcher> watcher;
  {
    absl::MutexLock lock(&mu_);
    auto it = watchers_.find(token);
    if (it == watchers_.end()) return;
    watcher = std::move(it->second);
    watchers_.erase(it);
  }
  absl::MutexLock lock(&watcher->mu);  // waits for a callback in progress (they do not block)
  watcher->active = false;
}

void JobManager::Record(const v1::Job& job, std::string message) {
  changes_.push_back({.seq = next_seq_++, .persist = true, .target = 0, .job = job, .message = std::move(message)});
}

void JobManager::Publish() {
  absl::MutexLock publishing(&publish_mu_);
  while (true) {
    Change change;
    std::vector<std::shared_ptr<Watcher>> targets;
    {
      absl::MutexLock lock(&mu_);
      if (changes_.empty()) return;
      change = changes_.front();  // stays queued (and visible to Get) until persisted
      for (const auto& [token, watcher] : watchers_) {
        const bool addressed = change.target == 0 ? watcher->job_id == change.job.id() : change.target == token;
        if (addressed && watcher->from_seq <= change.seq) targets.push_back(watcher);
      }
    }
    if (change.persist) {
      if (absl::Status s = store_->Update(change.job); !s.ok()) LogLine(std::cerr, absl::StrCat("dtfcn-trainer: ", s.message()));
      if (!change.message.empty()) {
        if (absl::Status s = store_->AppendLog(change.job.id(), change.message); !s.ok()) {
          LogLine(std::cerr, absl::StrCat("dtfcn-trainer: ", s.message()));
        }
        LogLine(std::cout, absl::StrCat(change.job.id(), ": ", change.message));  // the service log
      }
    }
    {
      absl::MutexLock lock(&mu_);
      changes_.pop_front();
    }
    v1::JobEvent event;
    *event.mutable_job() = std::move(change.job);
    event.set_message(std::move(change.message));
    for (const std::shared_ptr<Watcher>& w : targets) {
      absl::MutexLock lock(&w->mu);
      if (w->active) w->on_event(event);
    }
  }
}

void JobManager::CountStates() {
  if (metrics_.jobs == nullptr) return;
  int queued = 0, running = 0;
  for (const auto& [id, job] : live_) (job.state() == v1::Job::RUNNING ? running : queued)++;
  metrics_.jobs->Add({{"state", "queued"}}).Set(queued);
  metrics_.jobs->Add({{"state", "running"}}).Set(running);
}

void JobManager::CountFinished(v1::Job::State state) {
  if (metrics_.jobs_finished != nullptr) metrics_.jobs_finished->Add({{"state", StateName(state)}}).Increment();
}

void JobManager::Work() {
  while (true) {
    v1::Job job;
    {
      absl::MutexLock lock(&mu_);
      mu_.Await(absl::Condition(
          +[](JobManager* m) ABSL_EXCLUSIVE_LOCKS_REQUIRED(m->mu_) { return m->stopping_ || !m->queue_.empty(); },
          this));
      if (stopping_) return;
      const std::string id = queue_.front();
      queue_.pop_front();
      v1::Job& live = live_[id];
      const bool resumed = !live.started_at().empty();
      live.set_state(v1::Job::RUNNING);
      if (!resumed) live.set_started_at(NowRfc3339());
      cancel_[id] = false;
      interrupt_[id] = std::make_shared<std::atomic<bool>>(false);
      job = live;
      Record(job, resumed ? "running again, from its checkpoints" : "running");
      CountStates();
    }
    Publish();
    RunOne(std::move(job));
  }
}

void JobManager::RunOne(v1::Job job) {
  const std::string id = job.id();
  JobEnvironment env;
  env.data_root = options_.data_root;
  env.model_repository = options_.model_repository;
  env.checkpoint_dir = (fs::path(options_.state_dir) / "checkpoints" / id).string();
  env.threads = std::max(1, options_.threads / std::max(options_.max_concurrent_jobs, 1));
  env.max_model_parameters = options_.max_model_parameters;
  std::shared_ptr<std::atomic<bool>> interrupt;  // made by Work(); BeginStop and Cancel raise it
  {
    absl::MutexLock lock(&mu_);
    interrupt = interrupt_[id];
  }
  env.interrupt = interrupt.get();
  const absl::Time started = absl::Now();
  int epochs_done = 0;
  JobHooks hooks;
  hooks.on_epoch = [&](const EpochReport& r) { return OnEpoch(id, r, started, &epochs_done); };
  hooks.on_progress = [&](const v1::Job& updated) { OnFoldDone(id, updated); };
  hooks.may_publish = [&] { return MayPublish(id); };
  // RunFold catches model code's exceptions; this catches the rest of the
  // run (loading, aggregating, publishing), so the worker thread goes on.
  const absl::Status status = StatusOfCall("the job", [&] { return RunJob(env, &job, hooks); });
  if (FinishRun(id, job, status)) {
    // Checkpoints only serve resumption; a finished job keeps its results in the store.
    std::error_code ec;
    fs::remove_all(env.checkpoint_dir, ec);
  }
  Publish();
}

bool JobManager::OnEpoch(const std::string& id, const EpochReport& r, absl::Time started, int* epochs_done) {
  {
    absl::MutexLock lock(&mu_);
    if (stopping_ || cancel_[id]) return false;
    if (!r.resumed && metrics_.epoch_seconds != nullptr) metrics_.epoch_seconds->Observe(r.seconds);
    ++*epochs_done;
    v1::Job& live = live_[id];
    v1::JobProgress* p = live.mutable_progress();
    p->set_fold(r.fold);
    p->set_folds(r.folds);
    p->set_epoch(r.epoch);
    p->set_epochs(r.epochs);
    p->set_train_loss(r.loss);
    p->set_train_accuracy(r.accuracy);
    p->set_epoch_seconds(r.seconds);
    const bool final_fit = live.spec().training().final_fit() || live.spec().publish().mode() != v1::PublishPolicy::NEVER;
    const int64_t total = int64_t{r.folds + (final_fit ? 1 : 0)} * r.epochs;
    const int64_t done = int64_t{r.fold} * r.epochs + r.epoch;
    const double per_epoch = absl::ToDoubleSeconds(absl::Now() - started) / std::max(*epochs_done, 1);
    p->set_eta_seconds(static_cast<double>(std::max<int64_t>(total - done, 0)) * per_epoch);
    Record(live, FormatEpochLine(r));
  }
  Publish();
  return true;
}

void JobManager::OnFoldDone(const std::string& id, const v1::Job& updated) {
  {
    absl::MutexLock lock(&mu_);
    v1::Job& live = live_[id];
    *live.mutable_cross_validation() = updated.cross_validation();
    const v1::FoldResult& fold = updated.cross_validation().folds(updated.cross_validation().folds_size() - 1);
    if (metrics_.folds_completed != nullptr) metrics_.folds_completed->Increment();
    Record(live, absl::StrFormat("fold %d/%d done: test accuracy %.2f%%, edit %.2f, F1@50 %.2f", fold.fold() + 1,
                                 updated.spec().training().folds(), fold.test().frame_accuracy(),
                                 fold.test().edit_score(), fold.test().f1_at_50()));
  }
  Publish();
}

bool JobManager::MayPublish(const std::string& id) {
  absl::MutexLock lock(&mu_);
  if (cancel_[id] || stopping_) return false;
  publishing_.insert(id);
  return true;
}

bool JobManager::FinishRun(const std::string& id, const v1::Job& job, const absl::Status& status) {
  absl::MutexLock lock(&mu_);
  v1::Job& live = live_[id];
  // A run that ended OK is SUCCEEDED whatever came meanwhile: if it
  // published, its version is live (publication is the commit point).
  if (!status.ok() && stopping_ && !cancel_[id]) {
    live.set_state(v1::Job::QUEUED);
    interrupt_.erase(id);
    publishing_.erase(id);
    Record(live, absl::StrCat("interrupted by shutdown (", status.message(),
                              "); resumes from its last whole epoch at the next start"));
    return false;
  }
  std::string message;
  if (!status.ok() && cancel_[id]) {
    live.set_state(v1::Job::CANCELLED);
    message = absl::StrCat("cancelled (", status.message(), "); nothing published");
  } else if (status.ok()) {
    live.set_state(v1::Job::SUCCEEDED);
    *live.mutable_cross_validation() = job.cross_validation();
    live.set_published(job.published());
    live.set_published_version(job.published_version());
    live.set_publish_reason(job.publish_reason());
    message = job.published() ? absl::StrFormat("succeeded; published %s version %d (%s)", job.spec().model_name(),
                                                job.published_version(), job.publish_reason())
                              : absl::StrCat("succeeded; not published: ", job.publish_reason());
    if (cancel_[id]) absl::StrAppend(&message, " (a cancel came after its last epoch: too late to stop it)");
    if (metrics_.publish_decisions != nullptr) {
      metrics_.publish_decisions->Add({{"decision", job.published() ? "published" : "skipped"}}).Increment();
    }
    if (job.published() && metrics_.published_version != nullptr) {
      metrics_.published_version->Add({{"model", job.spec().model_name()}}).Set(static_cast<double>(job.published_version()));
    }
  } else {
    live.set_state(v1::Job::FAILED);
    live.set_error(std::string(status.message()));
    message = absl::StrCat("failed: ", status.message());
  }
  live.set_finished_at(NowRfc3339());
  const v1::Job ended = live;
  live_.erase(id);
  cancel_.erase(id);
  interrupt_.erase(id);
  publishing_.erase(id);
  Record(ended, message);
  CountStates();
  CountFinished(ended.state());
  return true;
}

}  // namespace dtfcn::server

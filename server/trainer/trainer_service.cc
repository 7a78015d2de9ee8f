#include "server/trainer/trainer_service.h"

#include <deque>

#include "absl/strings/str_cat.h"
#include "model/eval/calibration.h"
#include "model/util/clock.h"
#include "server/common/refused_call.h"
#include "server/common/status_util.h"
#include "server/common/tsan_handoff.h"
#include "server/trainer/dataset_upload.h"

namespace dtfcn::server {
namespace {

using Clock = std::chrono::steady_clock;

absl::Status Draining() { return absl::UnavailableError("the trainer is shutting down"); }
absl::Status QueueFull() { return absl::ResourceExhaustedError("the trainer's work queue is full; retry later"); }

// Compares every byte whatever differs first, so that the time an answer
// takes does not tell a caller how much of a guessed token was right.
bool ConstantTimeEquals(absl::string_view given, absl::string_view expected) {
  unsigned char differ = given.size() == expected.size() ? 0 : 1;
  for (size_t i = 0; i < expected.size(); ++i) {
    differ |= static_cast<unsigned char>(expected[i] ^ (i < given.size() ? given[i] : ~expected[i]));
  }
  return differ == 0;
}

// A job as clients see it: without the folds' held-out statistics (the
// trainer's own, to fit the temperature and the novelty thresholds; ~20 KB a
// fold), with the fits.
v1::Job ForClients(v1::Job job) {
  ClearFoldStatistics(job.mutable_cross_validation());
  return job;
}

// One WatchJob call: the job's events in order, then OK once it has ended,
// or UNAVAILABLE when the trainer stops first. Subscribing reads the job
// store, so it runs on the work pool; until it returns the reactor only
// notes a cancellation. Events of a slow reader are bounded: superseded
// progress events are dropped.
class WatchReactor final : public grpc::ServerWriteReactor<v1::JobEvent> {
 public:
  WatchReactor(JobManager* jobs, WorkPool* pool, ServerMetrics* metrics, std::string id)
      : jobs_(jobs), metrics_(metrics) {
    absl::MutexLock lock(&mu_);
    subscribing_ = pool->TrySchedule([this, id = std::move(id)] { Subscribe(id); });
    if (!subscribing_) FinishOnce(ToGrpcStatus(QueueFull()));
  }

  void OnWriteDone(bool ok) override {
    GrpcCallbackScope callback(this);
    absl::MutexLock lock(&mu_);
    writing_ = false;
    if (!ok) return FinishOnce(grpc::Status(grpc::StatusCode::CANCELLED, "the watcher went away"));
    queue_.pop_front();
    WriteNext();
  }
  void OnCancel() override {
    GrpcCallbackScope callback(this);
    absl::MutexLock lock(&mu_);
    cancelled_ = true;
    if (!subscribing_) FinishOnce(grpc::Status(grpc::StatusCode::CANCELLED, "the call was cancelled"));
  }
  void OnDone() override {
    InGrpcCallback(this);
    int token;
    {
      absl::MutexLock lock(&mu_);
      done_ = true;
      // The call can end inside Subscribe(): its first event (a job that has
      // already ended) is written and the call finished before Subscribe()
      // returns the token. Then Subscribe() releases the reactor.
      if (subscribing_) return;
      token = token_;
    }
    Release(token);
  }

 private:
  static constexpr size_t kMaxQueued = 256;

  void Subscribe(const std::string& id) {
    auto token = jobs_->Subscribe(
        id, [this](const v1::JobEvent& e) { OnEvent(e); }, [this] { OnStop(); });
    {
      absl::MutexLock lock(&mu_);
      subscribing_ = false;
      if (!done_) {
        if (!token.ok()) return FinishOnce(ToGrpcStatus(token.status()));
        token_ = *token;
        if (cancelled_) FinishOnce(grpc::Status(grpc::StatusCode::CANCELLED, "the call was cancelled"));
        return;
      }
    }
    Release(token.ok() ? *token : 0);
  }
  // Once the call is done and Subscribe() has returned: the last use of the reactor.
  void Release(int token) {
    if (token > 0) jobs_->Unsubscribe(token);  // after it returns, no event reaches this reactor
    delete this;
  }
  void OnEvent(const v1::JobEvent& event) {
    v1::JobEvent sent;
    *sent.mutable_job() = ForClients(event.job());
    sent.set_message(event.message());
    absl::MutexLock lock(&mu_);
    if (finished_ || ending_) return;
    if (queue_.size() >= kMaxQueued) queue_.erase(queue_.begin() + 1);  // keep the one being written
    queue_.push_back(std::move(sent));
    if (JobManager::Finished(queue_.back().job().state())) End(grpc::Status::OK);
    WriteNext();
  }
  // The trainer stops: what is queued goes out, then UNAVAILABLE.
  void OnStop() {
    absl::MutexLock lock(&mu_);
    End(grpc::Status(grpc::StatusCode::UNAVAILABLE,
                     "the trainer is shutting down; a queued or running job resumes when it starts again"));
    WriteNext();
  }
  void End(grpc::Status status) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (ending_) return;
    ending_ = true;
    end_status_ = std::move(status);
  }
  void WriteNext() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (writing_ || finished_) return;
    if (queue_.empty()) {
      if (ending_) FinishOnce(end_status_);
      return;
    }
    writing_ = true;
    BeforeGrpcOperation(this);
    StartWrite(&queue_.front());
  }
  void FinishOnce(const grpc::Status& status) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (finished_) return;
    finished_ = true;
    metrics_->RecordRequest("WatchJob", "", 0, CodeName(status.error_code()), SecondsSince(start_));
    BeforeGrpcOperation(this);
    Finish(status);
  }

  JobManager* const jobs_;
  ServerMetrics* const metrics_;
  const Clock::time_point start_ = Clock::now();
  absl::Mutex mu_;  // guards everything below
  int token_ ABSL_GUARDED_BY(mu_) = 0;
  bool subscribing_ ABSL_GUARDED_BY(mu_) = false;  // Subscribe() queued or running on the pool
  bool cancelled_ ABSL_GUARDED_BY(mu_) = false;
  std::deque<v1::JobEvent> queue_ ABSL_GUARDED_BY(mu_);  // front() is being written
  bool writing_ ABSL_GUARDED_BY(mu_) = false;
  bool ending_ ABSL_GUARDED_BY(mu_) = false;  // end_status_ goes out once the queue is empty
  grpc::Status end_status_ ABSL_GUARDED_BY(mu_);
  bool finished_ ABSL_GUARDED_BY(mu_) = false;
  bool done_ ABSL_GUARDED_BY(mu_) = false;  // OnDone() has run
};

// One UploadDataset call: header, then chunks, then (on half-close) commit.
// Each message is written (and the commit validated) on the work pool; the
// next read starts only when that is done, so one message is handled at a
// time and no lock is needed. A cancelled call, like a failed one, leaves
// no staging folder behind.
class UploadReactor final : public grpc::ServerReadReactor<v1::UploadDatasetRequest> {
 public:
  UploadReactor(grpc::CallbackServerContext* context, std::string data_root, int64_t max_bytes, v1::Dataset* response,
                WorkPool* pool, ServerMetrics* metrics)
      : context_(context),
        data_root_(std::move(data_root)),
        max_bytes_(max_bytes),
        response_(response),
        pool_(pool),
        metrics_(metrics) {
    BeforeGrpcOperation(this);
    StartRead(&request_);
  }
  void OnReadDone(bool ok) override {
    GrpcCallbackScope callback(this);
    if (!pool_->TrySchedule([this, ok] { Handle(ok); })) End(QueueFull());
  }
  void OnDone() override {
    InGrpcCallback(this);
    delete this;
  }

 private:
  // On the pool: the message just read, or (ok == false) the end of the call.
  void Handle(bool ok) {
    if (!ok) {
      if (context_->IsCancelled()) return End(absl::CancelledError("the upload was cancelled"));
      if (upload_ == nullptr) return End(absl::InvalidArgumentError("the upload ended before its header"));
      auto dataset = upload_->Commit();
      if (dataset.ok()) *response_ = *std::move(dataset);
      return End(dataset.status());
    }
    if (upload_ == nullptr) {
      if (!request_.has_header()) return End(absl::InvalidArgumentError("the first message of an upload must be its header"));
      auto upload = DatasetUpload::Start(data_root_, request_.header(), max_bytes_);
      if (!upload.ok()) return End(upload.status());
      upload_ = *std::move(upload);
    } else if (request_.has_chunk()) {
      if (absl::Status s = upload_->Append(request_.chunk()); !s.ok()) return End(s);
    } else {
      return End(absl::InvalidArgumentError("a second header in one upload"));
    }
    BeforeGrpcOperation(this);
    StartRead(&request_);
  }
  void End(const absl::Status& status) {
    upload_.reset();  // an unfinished upload leaves nothing behind
    const grpc::Status g = ToGrpcStatus(status);
    metrics_->RecordRequest("UploadDataset", "", 0, CodeName(g.error_code()), SecondsSince(start_));
    BeforeGrpcOperation(this);
    Finish(g);
  }

  grpc::CallbackServerContext* const context_;
  const std::string data_root_;
  const int64_t max_bytes_;
  v1::Dataset* const response_;
  WorkPool* const pool_;
  ServerMetrics* const metrics_;
  const Clock::time_point start_ = Clock::now();
  v1::UploadDatasetRequest request_;
  std::unique_ptr<DatasetUpload> upload_;
};

}  // namespace

TrainerService::TrainerService(JobManager* jobs, WorkPools pools, ServerMetrics* metrics, std::string auth_token,
                               std::string data_root, int64_t max_upload_bytes)
    : jobs_(jobs),
      pools_(pools),
      metrics_(metrics),
      auth_token_(std::move(auth_token)),
      data_root_(std::move(data_root)),
      max_upload_bytes_(max_upload_bytes) {}

absl::Status TrainerService::Authorize(grpc::CallbackServerContext* context) const {
  if (auth_token_.empty()) return absl::OkStatus();
  const auto& metadata = context->client_metadata();
  auto it = metadata.find("authorization");
  if (it == metadata.end()) {
    return absl::UnauthenticatedError("this call changes the trainer's state and needs 'authorization: Bearer <token>'");
  }
  if (!ConstantTimeEquals(absl::string_view(it->second.data(), it->second.size()), "Bearer " + auth_token_)) {
    return absl::UnauthenticatedError("the bearer token is not the trainer's");
  }
  return absl::OkStatus();
}

grpc::ServerUnaryReactor* TrainerService::HandOver(grpc::CallbackServerContext* context, const char* method,
                                                   bool mutating, WorkPool* pool, std::function<absl::Status()> work) {
  const auto start = Clock::now();
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  auto finish = [this, reactor, method, start](const absl::Status& status) {
    const grpc::Status g = ToGrpcStatus(status);
    metrics_->RecordRequest(method, "", 0, CodeName(g.error_code()), SecondsSince(start));
    reactor->Finish(g);
  };
  absl::Status status = draining_ ? Draining() : mutating ? Authorize(context) : absl::OkStatus();
  auto guarded = [this, method, finish, work = std::move(work)] {
    bool threw = false;
    const absl::Status s = StatusOfCall(method, work, &threw);
    if (threw) metrics_->RecordInternalError(method);
    finish(s);
  };
  if (status.ok() && pool->TrySchedule(std::move(guarded))) return reactor;
  finish(status.ok() ? QueueFull() : status);
  return reactor;
}

grpc::ServerUnaryReactor* TrainerService::SubmitJob(grpc::CallbackServerContext* context,
                                                    const v1::SubmitJobRequest* request, v1::Job* response) {
  // Validation loads and hashes the whole dataset: seconds for a large one.
  return HandOver(context, "SubmitJob", /*mutating=*/true, pools_.datasets, [this, request, response] {
    auto job = jobs_->Submit(request->spec());
    if (job.ok()) *response = ForClients(*std::move(job));
    return job.status();
  });
}

grpc::ServerUnaryReactor* TrainerService::GetJob(grpc::CallbackServerContext* context, const v1::GetJobRequest* request,
                                                 v1::Job* response) {
  return HandOver(context, "GetJob", /*mutating=*/false, pools_.jobs, [this, request, response] {
    auto job = jobs_->Get(request->id());
    if (job.ok()) *response = ForClients(*std::move(job));
    return job.status();
  });
}

grpc::ServerUnaryReactor* TrainerService::ListJobs(grpc::CallbackServerContext* context,
                                                   const v1::ListJobsRequest* request, v1::ListJobsResponse* response) {
  return HandOver(context, "ListJobs", /*mutating=*/false, pools_.jobs, [this, request, response] {
    auto jobs = jobs_->List(request->state());
    if (jobs.ok()) {
      for (v1::Job& job : *jobs) *response->add_jobs() = ForClients(std::move(job));
    }
    return jobs.status();
  });
}

grpc::ServerWriteReactor<v1::JobEvent>* TrainerService::WatchJob(grpc::CallbackServerContext* context,
                                                                 const v1::WatchJobRequest* request) {
  if (draining_) {
    metrics_->RecordRequest("WatchJob", "", 0, "UNAVAILABLE", 0);
    return new RefusedCall<grpc::ServerWriteReactor<v1::JobEvent>>(ToGrpcStatus(Draining()));
  }
  return new WatchReactor(jobs_, pools_.jobs, metrics_, request->id());
}

grpc::ServerUnaryReactor* TrainerService::CancelJob(grpc::CallbackServerContext* context,
                                                    const v1::CancelJobRequest* request, v1::Job* response) {
  return HandOver(context, "CancelJob", /*mutating=*/true, pools_.jobs, [this, request, response] {
    auto job = jobs_->Cancel(request->id());
    if (job.ok()) *response = ForClients(*std::move(job));
    return job.status();
  });
}

grpc::ServerReadReactor<v1::UploadDatasetRequest>* TrainerService::UploadDataset(grpc::CallbackServerContext* context,
                                                                                 v1::Dataset* response) {
  absl::Status refused = draining_ ? Draining() : Authorize(context);
  if (!refused.ok()) {
    const grpc::Status g = ToGrpcStatus(refused);
    metrics_->RecordRequest("UploadDataset", "", 0, CodeName(g.error_code()), 0);
    return new RefusedCall<grpc::ServerReadReactor<v1::UploadDatasetRequest>>(g);
  }
  return new UploadReactor(context, data_root_, max_upload_bytes_, response, pools_.datasets, metrics_);
}

grpc::ServerUnaryReactor* TrainerService::ListDatasets(grpc::CallbackServerContext* context,
                                                       const v1::ListDatasetsRequest* request,
                                                       v1::ListDatasetsResponse* response) {
  // Loads every dataset under the data root, so its figures are right.
  return HandOver(context, "ListDatasets", /*mutating=*/false, pools_.datasets, [this, response] {
    for (v1::Dataset& d : jobs_->ListDatasets()) *response->add_datasets() = std::move(d);
    return absl::OkStatus();
  });
}

}  // namespace dtfcn::server

#include "server/trainer/trainer_service.h"

#include <deque>

#include "absl/strings/str_cat.h"
#include "model/util/tsan_handoff.h"
#include "server/common/status_util.h"
#include "server/trainer/dataset_upload.h"

namespace dtfcn::server {
namespace {

using Clock = std::chrono::steady_clock;

absl::Status Draining() { return absl::UnavailableError("the trainer is shutting down"); }

// One WatchJob call: the job's events in order, then OK once it has ended.
// Events of a slow reader are bounded: superseded progress events are dropped.
class WatchReactor final : public grpc::ServerWriteReactor<v1::JobEvent> {
 public:
  WatchReactor(JobManager* jobs, const std::string& id) : jobs_(jobs) {
    auto token = jobs_->Subscribe(id, [this](const v1::JobEvent& e) { OnEvent(e); });
    absl::MutexLock lock(&mu_);
    if (!token.ok()) {
      FinishOnce(ToGrpcStatus(token.status()));
      return;
    }
    token_ = *token;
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
    FinishOnce(grpc::Status(grpc::StatusCode::CANCELLED, "the call was cancelled"));
  }
  void OnDone() override {
    InGrpcCallback(this);
    if (token_ > 0) jobs_->Unsubscribe(token_);
    delete this;
  }

 private:
  static constexpr size_t kMaxQueued = 256;

  void OnEvent(const v1::JobEvent& event) {
    absl::MutexLock lock(&mu_);
    if (finished_) return;
    if (queue_.size() >= kMaxQueued) queue_.erase(queue_.begin() + 1);  // keep the one being written
    queue_.push_back(event);
    if (JobManager::Finished(event.job().state())) ended_ = true;
    WriteNext();
  }
  void WriteNext() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (writing_ || finished_) return;
    if (queue_.empty()) {
      if (ended_) FinishOnce(grpc::Status::OK);
      return;
    }
    writing_ = true;
    BeforeGrpcOperation(this);
    StartWrite(&queue_.front());
  }
  void FinishOnce(const grpc::Status& status) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (finished_) return;
    finished_ = true;
    BeforeGrpcOperation(this);
    Finish(status);
  }

  JobManager* jobs_;
  int token_ = 0;
  absl::Mutex mu_;
  std::deque<v1::JobEvent> queue_ ABSL_GUARDED_BY(mu_);  // front() is being written
  bool writing_ ABSL_GUARDED_BY(mu_) = false;
  bool ended_ ABSL_GUARDED_BY(mu_) = false;
  bool finished_ ABSL_GUARDED_BY(mu_) = false;
};

class RefuseUpload final : public grpc::ServerReadReactor<v1::UploadDatasetRequest> {
 public:
  explicit RefuseUpload(grpc::Status status) {
    BeforeGrpcOperation(this);
    Finish(status);
  }
  void OnDone() override {
    InGrpcCallback(this);
    delete this;
  }
};

// One UploadDataset call: header, then chunks, then (on half-close) commit.
// Reads are sequential, so no lock is needed.
class UploadReactor final : public grpc::ServerReadReactor<v1::UploadDatasetRequest> {
 public:
  UploadReactor(std::string data_root, int64_t max_bytes, v1::Dataset* response, ServerMetrics* metrics)
      : data_root_(std::move(data_root)), max_bytes_(max_bytes), response_(response), metrics_(metrics) {
    BeforeGrpcOperation(this);
    StartRead(&request_);
  }
  void OnReadDone(bool ok) override {
    GrpcCallbackScope callback(this);
    absl::Status s;
    if (!ok) {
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
      if (s = upload_->Append(request_.chunk()); !s.ok()) return End(s);
    } else {
      return End(absl::InvalidArgumentError("a second header in one upload"));
    }
    BeforeGrpcOperation(this);
    StartRead(&request_);
  }
  void OnDone() override {
    InGrpcCallback(this);
    delete this;
  }

 private:
  void End(const absl::Status& status) {
    upload_.reset();  // an unfinished upload leaves nothing behind
    const grpc::Status g = ToGrpcStatus(status);
    metrics_->RecordRequest("UploadDataset", "", 0, CodeName(g.error_code()),
                            std::chrono::duration<double>(Clock::now() - start_).count());
    BeforeGrpcOperation(this);
    Finish(g);
  }

  const std::string data_root_;
  const int64_t max_bytes_;
  v1::Dataset* response_;
  ServerMetrics* metrics_;
  const Clock::time_point start_ = Clock::now();
  v1::UploadDatasetRequest request_;
  std::unique_ptr<DatasetUpload> upload_;
};

}  // namespace

TrainerService::TrainerService(JobManager* jobs, ServerMetrics* metrics, std::string auth_token, std::string data_root,
                               int64_t max_upload_bytes)
    : jobs_(jobs),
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
  if (std::string(it->second.data(), it->second.size()) != "Bearer " + auth_token_) {
    return absl::UnauthenticatedError("the bearer token is not the trainer's");
  }
  return absl::OkStatus();
}

grpc::ServerUnaryReactor* TrainerService::Reply(grpc::CallbackServerContext* context, const char* method,
                                                const absl::Status& status, Clock::time_point start) {
  const grpc::Status g = ToGrpcStatus(status);
  metrics_->RecordRequest(method, "", 0, CodeName(g.error_code()),
                          std::chrono::duration<double>(Clock::now() - start).count());
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  reactor->Finish(g);
  return reactor;
}

grpc::ServerUnaryReactor* TrainerService::SubmitJob(grpc::CallbackServerContext* context,
                                                    const v1::SubmitJobRequest* request, v1::Job* response) {
  const auto start = Clock::now();
  absl::Status status = draining_ ? Draining() : Authorize(context);
  if (status.ok()) {
    // Validation loads the dataset (well under a second for the benchmark's 70 takes).
    auto job = jobs_->Submit(request->spec());
    status = job.status();
    if (job.ok()) *response = *std::move(job);
  }
  return Reply(context, "SubmitJob", status, start);
}

grpc::ServerUnaryReactor* TrainerService::GetJob(grpc::CallbackServerContext* context, const v1::GetJobRequest* request,
                                                 v1::Job* response) {
  const auto start = Clock::now();
  auto job = jobs_->Get(request->id());
  if (job.ok()) *response = *std::move(job);
  return Reply(context, "GetJob", job.status(), start);
}

grpc::ServerUnaryReactor* TrainerService::ListJobs(grpc::CallbackServerContext* context,
                                                   const v1::ListJobsRequest* request, v1::ListJobsResponse* response) {
  const auto start = Clock::now();
  auto jobs = jobs_->List(request->state());
  if (jobs.ok()) {
    for (v1::Job& job : *jobs) *response->add_jobs() = std::move(job);
  }
  return Reply(context, "ListJobs", jobs.status(), start);
}

grpc::ServerWriteReactor<v1::JobEvent>* TrainerService::WatchJob(grpc::CallbackServerContext* context,
                                                                 const v1::WatchJobRequest* request) {
  return new WatchReactor(jobs_, request->id());
}

grpc::ServerUnaryReactor* TrainerService::CancelJob(grpc::CallbackServerContext* context,
                                                    const v1::CancelJobRequest* request, v1::Job* response) {
  const auto start = Clock::now();
  absl::Status status = draining_ ? Draining() : Authorize(context);
  if (status.ok()) {
    auto job = jobs_->Cancel(request->id());
    status = job.status();
    if (job.ok()) *response = *std::move(job);
  }
  return Reply(context, "CancelJob", status, start);
}

grpc::ServerReadReactor<v1::UploadDatasetRequest>* TrainerService::UploadDataset(grpc::CallbackServerContext* context,
                                                                                 v1::Dataset* response) {
  if (draining_) return new RefuseUpload(ToGrpcStatus(Draining()));
  if (absl::Status s = Authorize(context); !s.ok()) return new RefuseUpload(ToGrpcStatus(s));
  return new UploadReactor(data_root_, max_upload_bytes_, response, metrics_);
}

grpc::ServerUnaryReactor* TrainerService::ListDatasets(grpc::CallbackServerContext* context,
                                                       const v1::ListDatasetsRequest* request,
                                                       v1::ListDatasetsResponse* response) {
  const auto start = Clock::now();
  for (v1::Dataset& d : jobs_->ListDatasets()) *response->add_datasets() = std::move(d);
  return Reply(context, "ListDatasets", absl::OkStatus(), start);
}

}  // namespace dtfcn::server

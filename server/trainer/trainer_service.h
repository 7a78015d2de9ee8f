// dtfcn.v1.Trainer over the JobManager (gRPC callback API).
#ifndef DTFCN_SERVER_TRAINER_TRAINER_SERVICE_H_
#define DTFCN_SERVER_TRAINER_TRAINER_SERVICE_H_

#include <atomic>
#include <string>

#include "dtfcn/v1/trainer.grpc.pb.h"
#include "server/common/metrics.h"
#include "server/trainer/job_manager.h"

namespace dtfcn::server {

class TrainerService final : public v1::Trainer::CallbackService {
 public:
  // `auth_token` non-empty: mutating calls need "authorization: Bearer <token>".
  // Uploads go under `data_root`, at most `max_upload_bytes` each.
  TrainerService(JobManager* jobs, ServerMetrics* metrics, std::string auth_token, std::string data_root,
                 int64_t max_upload_bytes);

  grpc::ServerUnaryReactor* SubmitJob(grpc::CallbackServerContext* context, const v1::SubmitJobRequest* request,
                                      v1::Job* response) override;
  grpc::ServerUnaryReactor* GetJob(grpc::CallbackServerContext* context, const v1::GetJobRequest* request,
                                   v1::Job* response) override;
  grpc::ServerUnaryReactor* ListJobs(grpc::CallbackServerContext* context, const v1::ListJobsRequest* request,
                                     v1::ListJobsResponse* response) override;
  grpc::ServerWriteReactor<v1::JobEvent>* WatchJob(grpc::CallbackServerContext* context,
                                                   const v1::WatchJobRequest* request) override;
  grpc::ServerUnaryReactor* CancelJob(grpc::CallbackServerContext* context, const v1::CancelJobRequest* request,
                                      v1::Job* response) override;
  grpc::ServerReadReactor<v1::UploadDatasetRequest>* UploadDataset(grpc::CallbackServerContext* context,
                                                                   v1::Dataset* response) override;
  grpc::ServerUnaryReactor* ListDatasets(grpc::CallbackServerContext* context, const v1::ListDatasetsRequest* request,
                                         v1::ListDatasetsResponse* response) override;

  void StartDraining() { draining_ = true; }

 private:
  // UNAUTHENTICATED unless the call carries the token (when one is set).
  absl::Status Authorize(grpc::CallbackServerContext* context) const;
  // Finishes a unary call and counts it.
  grpc::ServerUnaryReactor* Reply(grpc::CallbackServerContext* context, const char* method, const absl::Status& status,
                                  std::chrono::steady_clock::time_point start);

  JobManager* jobs_;
  ServerMetrics* metrics_;
  const std::string auth_token_;
  const std::string data_root_;
  const int64_t max_upload_bytes_;
  std::atomic<bool> draining_{false};
};

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_TRAINER_TRAINER_SERVICE_H_

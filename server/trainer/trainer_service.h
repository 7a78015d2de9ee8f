// dtfcn.v1.Trainer over the JobManager (gRPC callback API). Reactions only
// check the call and hand it over: job-store reads and writes, dataset
// validation and upload writes run on the work pool, so no gRPC callback
// thread waits for a disk (see WorkPools).
#ifndef DTFCN_SERVER_TRAINER_TRAINER_SERVICE_H_
#define DTFCN_SERVER_TRAINER_TRAINER_SERVICE_H_

#include <atomic>
#include <functional>
#include <string>

#include "dtfcn/v1/trainer.grpc.pb.h"
#include "server/common/metrics.h"
#include "server/common/work_pool.h"
#include "server/trainer/job_manager.h"

namespace dtfcn::server {

// Where the calls' work runs: two pools, so that job calls never wait
// behind dataset checks, however many of those are in progress.
struct WorkPools {
  WorkPool* jobs;      // job-store reads and writes: Get, List, Cancel, Watch
  WorkPool* datasets;  // dataset checks and files: Submit, ListDatasets, Upload
};

class TrainerService final : public v1::Trainer::CallbackService {
 public:
  // `auth_token` non-empty: mutating calls need "authorization: Bearer <token>".
  // Uploads go under `data_root`, at most `max_upload_bytes` each. `pools`
  // run the calls' work; a full queue is RESOURCE_EXHAUSTED.
  TrainerService(JobManager* jobs, WorkPools pools, ServerMetrics* metrics, std::string auth_token,
                 std::string data_root, int64_t max_upload_bytes);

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

  // Every call that arrives from now on gets UNAVAILABLE.
  void StartDraining() { draining_ = true; }

 private:
  // UNAUTHENTICATED unless the call carries the token (when one is set).
  absl::Status Authorize(grpc::CallbackServerContext* context) const;
  // Refuses the call (draining, or a mutating call without the token) or
  // runs `work` on `pool`; finishes the call with its status and counts it.
  grpc::ServerUnaryReactor* HandOver(grpc::CallbackServerContext* context, const char* method, bool mutating,
                                     WorkPool* pool, std::function<absl::Status()> work);

  JobManager* jobs_;
  const WorkPools pools_;
  ServerMetrics* metrics_;
  const std::string auth_token_;
  const std::string data_root_;
  const int64_t max_upload_bytes_;
  std::atomic<bool> draining_{false};
};

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_TRAINER_TRAINER_SERVICE_H_

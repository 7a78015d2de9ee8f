// dtfcn.v1.Segmenter over the model repository (gRPC callback API).
#ifndef DTFCN_SERVER_SEGMENTER_SEGMENTER_SERVICE_H_
#define DTFCN_SERVER_SEGMENTER_SEGMENTER_SERVICE_H_

#include <atomic>
#include <cstdint>
#include <memory>

#include "absl/status/statusor.h"
#include "dtfcn/v1/segmenter.grpc.pb.h"
#include "model/io/motion.h"
#include "model/io/motion_proto.h"
#include "model/repository/repository.h"
#include "server/common/metrics.h"
#include "server/common/work_pool.h"
#include "server/segmenter/stream_reactor.h"
#include "server/segmenter/stream_scheduler.h"

namespace dtfcn::server {

using SegmenterLimits = MotionLimits;

class SegmenterService final : public v1::Segmenter::CallbackService {
 public:
  SegmenterService(ModelRepository* repository, WorkPool* pool, ServerMetrics* metrics, SegmenterLimits limits,
                   StreamLimits stream_limits = {}, StreamSchedulerOptions stream_scheduling = {});

  grpc::ServerUnaryReactor* Segment(grpc::CallbackServerContext* context, const v1::SegmentRequest* request,
                                    v1::SegmentResponse* response) override;
  grpc::ServerBidiReactor<v1::StreamSegmentRequest, v1::StreamSegmentResponse>* StreamSegment(
      grpc::CallbackServerContext* context) override;
  grpc::ServerUnaryReactor* ListModels(grpc::CallbackServerContext* context, const v1::ListModelsRequest* request,
                                       v1::ListModelsResponse* response) override;
  grpc::ServerUnaryReactor* GetModel(grpc::CallbackServerContext* context, const v1::GetModelRequest* request,
                                     v1::GetModelResponse* response) override;

  // New calls get UNAVAILABLE once draining.
  void StartDraining() { draining_ = true; }
  // Live StreamSegment sessions.
  int live_streams() const { return slots_.live(); }
  // Ends every open stream with UNAVAILABLE (at the end of the grace period).
  void StopStreams() { scheduler_.StopAll(); }

 private:
  // Runs the whole Segment request on a pool thread.
  absl::Status DoSegment(grpc::CallbackServerContext* context, const v1::SegmentRequest& request,
                         v1::SegmentResponse* response, std::string* model, int64_t* version);

  ModelRepository* repository_;
  WorkPool* pool_;
  ServerMetrics* metrics_;
  SegmenterLimits limits_;
  StreamLimits stream_limits_;
  SessionSlots slots_;  // before scheduler_, as the constructor initialises them
  StreamAdmission admission_;
  StreamScheduler scheduler_;
  std::atomic<bool> draining_{false};
};

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_SEGMENTER_SEGMENTER_SERVICE_H_

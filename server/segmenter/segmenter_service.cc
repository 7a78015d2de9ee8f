#include "server/segmenter/segmenter_service.h"

#include <chrono>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "model/encode/body.h"
#include "model/encode/encode.h"
#include "model/io/labels.h"
#include "model/util/clock.h"
#include "model/util/crash_point.h"
#include "model/util/status_macros.h"
#include "server/common/tsan_handoff.h"
#include "server/common/refused_call.h"
#include "server/common/status_util.h"

namespace dtfcn::server {
namespace {

// Finishes a unary call with a status and records it.
grpc::ServerUnaryReactor* FinishNow(grpc::CallbackServerContext* context, const grpc::Status& status) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  reactor->Finish(status);
  return reactor;
}

}  // namespace

SegmenterService::SegmenterService(ModelRepository* repository, WorkPool* pool, ServerMetrics* metrics,
                                   SegmenterLimits limits, StreamLimits stream_limits,
                                   StreamSchedulerOptions stream_scheduling)
    : repository_(repository),
      pool_(pool),
      metrics_(metrics),
      limits_(limits),
      stream_limits_(stream_limits),
      slots_(stream_limits.max_sessions, stream_limits.max_sessions_per_host),
      admission_(stream_limits.admission),
      scheduler_(stream_scheduling, metrics) {}

absl::Status SegmenterService::DoSegment(grpc::CallbackServerContext* context, const v1::SegmentRequest& request,
                                         v1::SegmentResponse* response, std::string* model, int64_t* version) {
  ASSIGN_OR_RETURN(std::shared_ptr<const ServedVersion> served, repository_->Get(request.model(), request.version()));
  *model = served->name;
  *version = served->version;
  ASSIGN_OR_RETURN(Motion motion, MotionFromProto(request.motion(), limits_));
  RETURN_IF_ERROR(CheckResampledLength(motion, served->servable->card().frame_rate(), limits_.max_frames));
  if (context->IsCancelled()) return absl::CancelledError("the client cancelled the call");
  if (context->deadline() < std::chrono::system_clock::now()) {
    return absl::DeadlineExceededError("deadline passed before the forward pass");
  }
  std::optional<SkeletonMap> map;
  if (!ChoosesMapAutomatically(request.skeleton_map())) {
    ASSIGN_OR_RETURN(map, SkeletonMapFromSpec(request.skeleton_map(), "skeleton_map"));
  }
  ASSIGN_OR_RETURN(FrameOutputs out, served->servable->Segment(motion, request.include_probabilities(),
                                                               map ? &*map : nullptr, !request.disable_unknown()));
  ThrowPoint("segment.respond");  // the fault tests' exception outside model code
  const v1::ModelCard& card = served->servable->card();
  response->set_model(served->name);
  response->set_version(served->version);
  response->set_num_frames(motion.num_frames);
  response->set_frame_rate(motion.frame_rate);
  response->set_model_frames(out.model_frames);
  response->set_skeleton_map(out.skeleton_map);
  for (const std::string& p : out.absent_points) response->add_absent_points(p);
  const int k = card.label_names_size();
  std::vector<int> segment_labels = out.labels;
  for (size_t t = 0; t < segment_labels.size(); ++t) {
    const bool no_data = !out.no_data.empty() && out.no_data[t];
    const bool unknown = !out.unknown.empty() && out.unknown[t];
    segment_labels[t] = SegmentLabel(out.labels[t], unknown, k, no_data);
    response->add_frame_labels(no_data ? kNoDataLabel : card.label_names(out.labels[t]));
  }
  if (!out.unknown.empty()) {
    response->mutable_frame_novelty()->Assign(out.novelty.begin(), out.novelty.end());
    response->mutable_frame_unknown()->Assign(out.unknown.begin(), out.unknown.end());
    response->set_novelty_threshold(out.novelty_threshold);
  }
  for (const ScoredSegment& s : ScoredSegments(segment_labels, out.confidence)) {
    v1::Segment* seg = response->add_segments();
    seg->set_label(SegmentLabelName(card, s.span.label));
    seg->set_start_frame(s.span.start);
    seg->set_end_frame(s.span.end);
    seg->set_confidence(static_cast<float>(s.confidence));
  }
  if (request.include_probabilities()) {
    response->mutable_probabilities()->set_num_labels(card.label_names_size());
    *response->mutable_probabilities()->mutable_label_names() = card.label_names();
    response->mutable_probabilities()->mutable_values()->Assign(out.probabilities.begin(), out.probabilities.end());
  }
  metrics_->AddFramesSegmented(served->name, served->version, motion.num_frames);
  if (!out.unknown.empty()) {
    int64_t unknown_frames = 0;
    for (char u : out.unknown) unknown_frames += u != 0;
    metrics_->AddUnknownFrames(served->name, served->version, motion.num_frames, unknown_frames,
                               HeldOutUnknownFraction(card));
    metrics_->RecordTakeUnknownFraction(served->name, static_cast<double>(unknown_frames) / out.unknown.size());
  }
  return absl::OkStatus();
}

grpc::ServerUnaryReactor* SegmenterService::Segment(grpc::CallbackServerContext* context,
                                                    const v1::SegmentRequest* request, v1::SegmentResponse* response) {
  const auto start = std::chrono::steady_clock::now();
  if (draining_) {
    metrics_->RecordRequest("Segment", "", 0, "UNAVAILABLE", 0);
    return FinishNow(context, grpc::Status(grpc::StatusCode::UNAVAILABLE, "server is shutting down"));
  }
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  // What the call holds while it waits: its request, already parsed.
  const int64_t bytes = static_cast<int64_t>(request->ByteSizeLong());
  const bool scheduled = pool_->TrySchedule(
      [this, context, request, response, reactor, start] {
        PausePoint("segment.start");  // the fault tests' slow call, to fill the queue behind it
        std::string model;  // metric labels only name a version that exists
        int64_t version = 0;
        bool threw = false;
        const absl::Status status = StatusOfCall(
            "Segment", [&] { return DoSegment(context, *request, response, &model, &version); }, &threw);
        if (threw) metrics_->RecordInternalError("Segment");
        const grpc::Status grpc_status = ToGrpcStatus(status);
        metrics_->RecordRequest("Segment", model, version, CodeName(grpc_status.error_code()), SecondsSince(start));
        reactor->Finish(grpc_status);
      },
      bytes);
  if (!scheduled) {
    metrics_->RecordRequest("Segment", "", 0, "RESOURCE_EXHAUSTED", 0);
    reactor->Finish(grpc::Status(
        grpc::StatusCode::RESOURCE_EXHAUSTED,
        absl::StrCat("inference queue is full (", pool_->queued(), " calls holding ", pool_->queued_bytes() >> 20,
                     " MiB wait; --max_queued_requests, --max_queued_mb); retry later")));
  }
  return reactor;
}

grpc::ServerBidiReactor<v1::StreamSegmentRequest, v1::StreamSegmentResponse>* SegmenterService::StreamSegment(
    grpc::CallbackServerContext* context) {
  if (draining_) {
    return new RefusedCall<grpc::ServerBidiReactor<v1::StreamSegmentRequest, v1::StreamSegmentResponse>>(
        grpc::Status(grpc::StatusCode::UNAVAILABLE, "server is shutting down"));
  }
  return StreamReactor::Start(context, repository_, &scheduler_, metrics_, &slots_, &admission_, stream_limits_);
}

grpc::ServerUnaryReactor* SegmenterService::ListModels(grpc::CallbackServerContext* context,
                                                       const v1::ListModelsRequest* request,
                                                       v1::ListModelsResponse* response) {
  for (const ModelStatus& model : repository_->List()) {
    v1::ModelStatus* m = response->add_models();
    m->set_name(model.name);
    for (const VersionStatus& v : model.versions) {
      v1::ModelVersionStatus* s = m->add_versions();
      s->set_version(v.version);
      s->set_reason(v.reason);
      switch (v.state) {
        case VersionState::kLoading: s->set_state(v1::ModelVersionStatus::LOADING); break;
        case VersionState::kReady: s->set_state(v1::ModelVersionStatus::READY); break;
        case VersionState::kError: s->set_state(v1::ModelVersionStatus::ERROR); break;
      }
    }
  }
  metrics_->RecordRequest("ListModels", "", 0, "OK", 0);
  return FinishNow(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* SegmenterService::GetModel(grpc::CallbackServerContext* context,
                                                     const v1::GetModelRequest* request,
                                                     v1::GetModelResponse* response) {
  auto served = repository_->Get(request->model(), request->version());
  grpc::Status status = ToGrpcStatus(served.status());
  if (served.ok()) {
    *response->mutable_card() = (*served)->servable->card();
    response->mutable_card()->set_model_name((*served)->name);  // the repository's name, whatever the card says
  }
  metrics_->RecordRequest("GetModel", served.ok() ? (*served)->name : "", served.ok() ? (*served)->version : 0,
                          CodeName(status.error_code()), 0);
  return FinishNow(context, status);
}

}  // namespace dtfcn::server

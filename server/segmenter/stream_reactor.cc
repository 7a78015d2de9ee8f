#include "server/segmenter/stream_reactor.h"

#include <algorithm>
#include <cmath>
#include <span>

#include "absl/strings/str_cat.h"
#include "model/util/crash_point.h"
#include "model/util/status_macros.h"
#include "server/common/tsan_handoff.h"
#include "server/common/status_util.h"

namespace dtfcn::server {

StreamReactor::StreamReactor(grpc::CallbackServerContext* context, ModelRepository* repository,
                             StreamScheduler* scheduler, ServerMetrics* metrics, SessionSlots* slots,
                             StreamLimits limits)
    : context_(context),
      repository_(repository),
      scheduler_(scheduler),
      metrics_(metrics),
      slots_(slots),
      host_(PeerHost(context->peer())),
      limits_(limits),
      last_activity_(absl::Now()) {}

StreamReactor* StreamReactor::Start(grpc::CallbackServerContext* context, ModelRepository* repository,
                                    StreamScheduler* scheduler, ServerMetrics* metrics, SessionSlots* slots,
                                    StreamLimits limits) {
  std::shared_ptr<StreamReactor> reactor(
      new StreamReactor(context, repository, scheduler, metrics, slots, limits));
  reactor->self_ = reactor;
  StreamReactor* call = reactor.get();
  call->Begin();
  return call;
}

void StreamReactor::Begin() {
  if (absl::Status slot = slots_->Acquire(host_); !slot.ok()) {
    absl::MutexLock lock(&mu_);
    FinishOnce(ToGrpcStatus(slot));
    return;
  }
  {
    absl::MutexLock lock(&mu_);
    counted_ = true;
    metrics_->active_streams().Increment();
  }
  // Registered from the start, so that a client that never sends a config
  // still times out; the scheduler may call CheckIdle() or Stop() from here
  // on, so everything they read is set above.
  scheduler_->Add(self_);
  registered_ = true;
  absl::MutexLock lock(&mu_);
  if (finished_) return;  // stopped meanwhile
  read_in_flight_ = true;
  BeforeGrpcOperation(this);
  StartRead(&request_);
}

absl::Status StreamReactor::Configure(const v1::StreamConfig& config) {
  auto served = repository_->Get(config.model(), config.version());
  if (!served.ok()) return served.status();
  if ((*served)->streaming == nullptr) {
    return absl::FailedPreconditionError(absl::StrCat("model '", (*served)->name, "' version ", (*served)->version,
                                                      " (", (*served)->servable->card().architecture().name(),
                                                      ") cannot stream; only dtfcn models do"));
  }
  const v1::ModelCard& card = (*served)->servable->card();
  ASSIGN_OR_RETURN(input_, StreamInput::Create(config, {card.joint_names().begin(), card.joint_names().end()},
                                               card.frame_rate(), limits_.max_chunk_frames, card.body(),
                                               AcceptsAbsentUpperBody(card)));
  served_ = *served;
  want_provisional_ = config.provisional_labels();
  flag_unknown_ = !config.disable_unknown() && served_->streaming->novelty() != nullptr;
  v1::StreamSegmentResponse ready;
  v1::StreamReady* r = ready.mutable_ready();
  r->set_model(served_->name);
  r->set_version(served_->version);
  for (const std::string& label : card.label_names()) r->add_label_names(label);
  if (flag_unknown_) r->add_label_names(kUnknownLabel);
  // The model's context at the stream's rate, plus a frame of resampling
  // (and, before, the previous frame the encoding takes velocities from).
  const double to_stream_rate = config.frame_rate() / card.frame_rate();
  const int64_t after = card.architecture().lookahead_frames();
  const int64_t before = card.architecture().receptive_field_frames() - after;
  r->set_lookahead_frames(static_cast<int64_t>(std::ceil(static_cast<double>(after) * to_stream_rate)) + 1);
  r->set_history_frames(static_cast<int64_t>(std::ceil(static_cast<double>(before) * to_stream_rate)) + 1);
  r->set_model_frame_rate(card.frame_rate());
  r->set_skeleton_map(input_.skeleton_map());
  for (const std::string& p : input_.absent_points()) r->add_absent_points(p);
  Enqueue(std::move(ready));
  return absl::OkStatus();
}

absl::Status StreamReactor::AcceptFrames(const v1::FrameChunk& chunk) {
  const bool was_empty = pending_.empty();
  RETURN_IF_ERROR(input_.Accept(chunk, &pending_));
  if (was_empty && !pending_.empty()) pending_since_ = absl::Now();
  return absl::OkStatus();
}

void StreamReactor::OnReadDone(bool ok) {
  GrpcCallbackScope callback(this);
  std::unique_ptr<StreamSession> new_session;
  bool wake = false;
  {
    absl::MutexLock lock(&mu_);
    read_in_flight_ = false;
    if (finished_) return;
    last_activity_ = absl::Now();
    if (!ok) {  // the client half-closed: flush the tail
      if (served_ == nullptr) {
        FinishOnce(grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "stream ended before a config message"));
        return;
      }
      input_done_ = true;
      wake = true;
    } else if (served_ == nullptr) {
      // Guarded: an exception here (bad_alloc) would end the process from a gRPC thread.
      absl::Status s = request_.has_config()
                           ? Guarded("stream config", [&]() ABSL_NO_THREAD_SAFETY_ANALYSIS {
                               return Configure(request_.config());  // mu_ is held: the lambda runs here
                             })
                           : absl::InvalidArgumentError("the first message of a stream must be a config");
      if (!s.ok()) {
        FinishOnce(ToGrpcStatus(s));
        return;
      }
      new_session = std::make_unique<StreamSession>(served_->streaming, request_.config().frame_rate(), flag_unknown_);
    } else if (request_.has_frames()) {
      absl::Status s = Guarded("stream input", [&]() ABSL_NO_THREAD_SAFETY_ANALYSIS {
        return AcceptFrames(request_.frames());  // mu_ is held: the lambda runs here
      });
      if (!s.ok()) {
        FinishOnce(ToGrpcStatus(s));
        return;
      }
      wake = true;
    } else {
      FinishOnce(grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "a second config message in one stream"));
      return;
    }
  }
  // Hand-overs to the scheduler, outside mu_ (its queue lock is a leaf, but
  // there is no need to nest them).
  if (new_session != nullptr) scheduler_->Attach(this, std::move(new_session));
  if (wake) scheduler_->Wake(this);
  absl::MutexLock lock(&mu_);
  MaybeReadMore();
}

absl::Status StreamReactor::Guarded(const char* where, absl::FunctionRef<absl::Status()> body) {
  bool threw = false;
  absl::Status status = StatusOfCall(where, body, &threw);
  if (threw) metrics_->RecordInternalError(where);
  return status;
}

void StreamReactor::FeedInput(StreamSession& session) {
  bool more = false;
  {
    absl::MutexLock lock(&mu_);
    if (!pending_.empty()) {
      const size_t per_frame = static_cast<size_t>(input_.model_joints()) * 3;
      const size_t slice = std::min(pending_.size(), static_cast<size_t>(limits_.max_frames_per_step) * per_frame);
      ThrowPoint("stream.feed");  // the fault tests' exception outside the engine's own catch
      session.Push(std::span<const float>(pending_.data(), slice));
      pending_.erase(pending_.begin(), pending_.begin() + static_cast<std::ptrdiff_t>(slice));
      fed_since_ = pending_since_;  // the rest arrived no earlier
      more = !pending_.empty();
      MaybeReadMore();  // reads may have paused for the engine to catch up
    }
    if (input_done_ && pending_.empty() && !session.finished()) session.Finish();
  }
  if (more) scheduler_->Wake(this);  // the next slice in the next step
}

void StreamReactor::AfterStep(StreamSession& session) {
  absl::MutexLock lock(&mu_);
  if (finished_) return;
  SendFinal(session);
  if (session.done() && !all_final_) {
    all_final_ = true;
    if (flag_unknown_ && final_frames_ > 0) {
      metrics_->RecordTakeUnknownFraction(served_->name, static_cast<double>(unknown_frames_) / final_frames_);
    }
    if (std::optional<ScoredSegment> last = runs_.Close(session.frames_final())) SendClose(*last);
    if (!write_in_flight_ && writes_.empty()) FinishOnce(grpc::Status::OK);
    return;
  }
  MaybeSendProvisional(session);
}

void StreamReactor::Fail(const absl::Status& status) {
  absl::MutexLock lock(&mu_);
  FinishOnce(ToGrpcStatus(status));
}

void StreamReactor::SendFinal(StreamSession& session) {
  std::vector<int> labels;
  std::vector<float> confidence, novelty;
  std::vector<char> unknown;
  const int64_t first = session.TakeFinal(&labels, &confidence, nullptr, &novelty, &unknown);
  if (labels.empty()) return;
  const v1::ModelCard& card = served_->servable->card();
  EnqueueLabels(first, labels, confidence, novelty, unknown, /*final=*/true);
  for (size_t i = 0; i < labels.size(); ++i) {
    const int64_t frame = first + static_cast<int64_t>(i);
    const int label = SegmentLabel(labels[i], !unknown.empty() && unknown[i], card.label_names_size());
    if (std::optional<ScoredSegment> closed = runs_.Add(frame, label, confidence[i])) SendClose(*closed);
    if (runs_.opened()) {
      v1::StreamSegmentResponse open;
      open.mutable_event()->set_kind(v1::SegmentEvent::OPEN);
      open.mutable_event()->mutable_segment()->set_label(SegmentLabelName(card, label));
      open.mutable_event()->mutable_segment()->set_start_frame(frame);
      Enqueue(std::move(open));
    }
  }
  metrics_->AddFramesSegmented(served_->name, served_->version, static_cast<int64_t>(labels.size()));
  final_frames_ += static_cast<int64_t>(labels.size());
  if (flag_unknown_) {
    int64_t unknown_frames = 0;
    for (char u : unknown) unknown_frames += u != 0;
    unknown_frames_ += unknown_frames;
    metrics_->AddUnknownFrames(served_->name, served_->version, static_cast<int64_t>(labels.size()), unknown_frames,
                               HeldOutUnknownFraction(card));
  }
  if (fed_since_ != absl::InfiniteFuture()) metrics_->RecordFinalLabelDelay(absl::ToDoubleSeconds(absl::Now() - fed_since_));
}

// Provisional labels cost a receptive-field window of work, so they go out
// at a bounded rate, and not while the client is behind on reading.
void StreamReactor::MaybeSendProvisional(const StreamSession& session) {
  if (!want_provisional_ || session.finished() || session.frames_final() == session.frames_received()) return;
  if (static_cast<int>(writes_.size()) >= limits_.max_pending_writes) return;
  const absl::Time now = absl::Now();
  if (now - last_provisional_ < limits_.provisional_interval) return;
  last_provisional_ = now;
  std::vector<int> labels;
  std::vector<float> confidence, novelty;
  std::vector<char> unknown;
  const absl::StatusOr<int64_t> first = session.Provisional(&labels, &confidence, &novelty, &unknown);
  if (!first.ok()) return FinishOnce(ToGrpcStatus(first.status()));
  EnqueueLabels(*first, labels, confidence, novelty, unknown, /*final=*/false);
}

void StreamReactor::EnqueueLabels(int64_t first, const std::vector<int>& labels, const std::vector<float>& confidence,
                                  const std::vector<float>& novelty, const std::vector<char>& unknown, bool final) {
  const v1::ModelCard& card = served_->servable->card();
  auto append = [&](v1::LabelUpdate* u) {
    for (size_t i = 0; i < labels.size(); ++i) {
      u->add_labels(card.label_names(labels[i]));
      u->add_confidences(confidence[i]);
    }
    u->mutable_novelty()->Add(novelty.begin(), novelty.end());
    for (char flagged : unknown) u->add_unknown(flagged != 0);
  };
  // Final labels that directly follow the last update still queued (not the
  // one being written) join it: a client that reads slower than steps come
  // gets fewer, larger messages, in the same order. Up to a size, so that
  // the count of queued messages still bounds what a slow reader makes us hold.
  constexpr int kMaxLabelsPerUpdate = 256;
  if (final && writes_.size() > 1 && writes_.back().has_labels()) {
    v1::LabelUpdate* last = writes_.back().mutable_labels();
    if (last->final() && last->first_frame() + last->labels_size() == first &&
        last->labels_size() + static_cast<int>(labels.size()) <= kMaxLabelsPerUpdate) {
      return append(last);
    }
  }
  v1::StreamSegmentResponse update;
  v1::LabelUpdate* u = update.mutable_labels();
  u->set_first_frame(first);
  u->set_final(final);
  append(u);
  Enqueue(std::move(update));
}

void StreamReactor::CheckIdle(absl::Time now) {
  absl::MutexLock lock(&mu_);
  if (finished_ || input_done_ || now - last_activity_ < limits_.idle_timeout) return;
  FinishOnce(grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                          absl::StrCat("no message read or written for ", absl::FormatDuration(limits_.idle_timeout),
                                       " (the server's --stream_idle_seconds)")));
}

void StreamReactor::Stop() {
  absl::MutexLock lock(&mu_);
  FinishOnce(grpc::Status(grpc::StatusCode::UNAVAILABLE,
                          "the server is shutting down and its grace period ended; reconnect elsewhere"));
}

void StreamReactor::SendClose(const ScoredSegment& segment) {
  v1::StreamSegmentResponse close;
  v1::Segment* s = close.mutable_event()->mutable_segment();
  close.mutable_event()->set_kind(v1::SegmentEvent::CLOSE);
  s->set_label(SegmentLabelName(served_->servable->card(), segment.span.label));
  s->set_start_frame(segment.span.start);
  s->set_end_frame(segment.span.end);
  s->set_confidence(static_cast<float>(segment.confidence));
  Enqueue(std::move(close));
}

void StreamReactor::Enqueue(v1::StreamSegmentResponse response) {
  writes_.push_back(std::move(response));
  if (!write_in_flight_) {
    write_in_flight_ = true;
    BeforeGrpcOperation(this);
    StartWrite(&writes_.front());
  }
}

void StreamReactor::OnWriteDone(bool ok) {
  GrpcCallbackScope callback(this);
  absl::MutexLock lock(&mu_);
  write_in_flight_ = false;
  last_activity_ = absl::Now();
  if (!ok) {
    FinishOnce(grpc::Status(grpc::StatusCode::UNAVAILABLE, "the client stopped reading"));
    return;
  }
  writes_.pop_front();
  if (!writes_.empty()) {
    write_in_flight_ = true;
    BeforeGrpcOperation(this);
    StartWrite(&writes_.front());
  } else if (all_final_) {
    FinishOnce(grpc::Status::OK);
  }
  MaybeReadMore();
}

void StreamReactor::MaybeReadMore() {
  if (finished_ || input_done_ || read_in_flight_) return;
  // Back-pressure both ways: a client that does not read, or a server behind
  // on computing, stops our reads, and HTTP/2 flow control then stops the client.
  if (static_cast<int>(writes_.size()) >= limits_.max_pending_writes) return;
  const int64_t pending_frames =
      input_.model_joints() == 0 ? 0 : static_cast<int64_t>(pending_.size() / (input_.model_joints() * 3));
  if (pending_frames >= limits_.max_pending_frames) return;
  read_in_flight_ = true;
  BeforeGrpcOperation(this);
  StartRead(&request_);
}

void StreamReactor::FinishOnce(const grpc::Status& status) {
  if (finished_) return;
  finished_ = true;
  // The slot frees with the final status, so a client that saw its stream
  // end can open the next one at once (OnDone may come later).
  if (counted_) {
    counted_ = false;
    slots_->Release(host_);
    metrics_->active_streams().Decrement();
  }
  BeforeGrpcOperation(this);
  Finish(status);
}

void StreamReactor::OnCancel() {
  GrpcCallbackScope callback(this);
  absl::MutexLock lock(&mu_);
  FinishOnce(grpc::Status(grpc::StatusCode::CANCELLED, "the call was cancelled"));
}

void StreamReactor::OnDone() {
  InGrpcCallback(this);
  if (registered_) scheduler_->Remove(this);
  // Deletes this reactor now, or when the scheduler lets go of it.
  std::shared_ptr<StreamReactor> last = std::move(self_);
}

}  // namespace dtfcn::server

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
                             StreamAdmission* admission, StreamLimits limits)
    : context_(context),
      repository_(repository),
      scheduler_(scheduler),
      metrics_(metrics),
      slots_(slots),
      admission_(admission),
      host_(PeerHost(context->peer())),
      limits_(limits),
      last_activity_(absl::Now()) {}

StreamReactor* StreamReactor::Start(grpc::CallbackServerContext* context, ModelRepository* repository,
                                    StreamScheduler* scheduler, ServerMetrics* metrics, SessionSlots* slots,
                                    StreamAdmission* admission, StreamLimits limits) {
  std::shared_ptr<StreamReactor> reactor(
      new StreamReactor(context, repository, scheduler, metrics, slots, admission, limits));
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
    slots_held_ = 1;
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

absl::StatusOr<StreamInput> StreamReactor::ConfigurePerformer(const v1::StreamConfig& config,
                                                              const PerformerRig& rig, Performer* performer,
                                                              v1::StreamReady* ready) {
  // A performer's errors say whose they are; a one-performer stream's stay as they were.
  const std::string whose = rig.name.empty() ? "" : absl::StrCat(rig.field, ": ");
  auto served = repository_->Get(rig.model, rig.version);
  if (!served.ok()) return absl::Status(served.status().code(), absl::StrCat(whose, served.status().message()));
  if ((*served)->streaming == nullptr) {
    return absl::FailedPreconditionError(absl::StrCat(whose, "model '", (*served)->name, "' version ",
                                                      (*served)->version, " (",
                                                      (*served)->servable->card().architecture().name(),
                                                      ") cannot stream; only dtfcn models do"));
  }
  const v1::ModelCard& card = (*served)->servable->card();
  ASSIGN_OR_RETURN(StreamInput input,
                   StreamInput::Create(rig.rig, {card.joint_names().begin(), card.joint_names().end()},
                                       card.frame_rate(), card.body(),
                                       AcceptsAbsentUpperBody(card), rig.field));
  performer->served = *served;
  performer->flag_unknown = !config.disable_unknown() && performer->served->streaming->novelty() != nullptr;
  ready->set_model(performer->served->name);
  ready->set_version(performer->served->version);
  for (const std::string& label : card.label_names()) ready->add_label_names(label);
  if (performer->flag_unknown) ready->add_label_names(kUnknownLabel);
  // The model's context at the stream's rate, plus a frame of resampling
  // (and, before, the previous frame the encoding takes velocities from).
  const double to_stream_rate = config.frame_rate() / card.frame_rate();
  const int64_t after = card.architecture().lookahead_frames();
  const int64_t before = card.architecture().receptive_field_frames() - after;
  ready->set_lookahead_frames(static_cast<int64_t>(std::ceil(static_cast<double>(after) * to_stream_rate)) + 1);
  ready->set_history_frames(static_cast<int64_t>(std::ceil(static_cast<double>(before) * to_stream_rate)) + 1);
  ready->set_model_frame_rate(card.frame_rate());
  ready->set_skeleton_map(input.skeleton_map());
  for (const std::string& p : input.absent_points()) ready->add_absent_points(p);
  return input;
}

absl::StatusOr<std::vector<std::unique_ptr<StreamSession>>> StreamReactor::Configure(const v1::StreamConfig& config) {
  ASSIGN_OR_RETURN(const std::vector<PerformerRig> rigs, PerformerRigs(config, limits_.max_performers));
  multi_ = !config.performers().empty();
  // Every performer is a session: it takes a slot as a one-performer stream does.
  while (slots_held_ < static_cast<int>(rigs.size())) {
    RETURN_IF_ERROR(slots_->Acquire(host_));
    ++slots_held_;
  }
  std::vector<StreamInput> inputs;
  std::vector<std::string> names;
  v1::StreamSegmentResponse ready;
  performers_.resize(rigs.size());
  for (size_t p = 0; p < rigs.size(); ++p) {
    v1::StreamReady* r = multi_ ? ready.mutable_ready()->add_performers() : ready.mutable_ready();
    if (multi_) r->set_performer(rigs[p].name);
    ASSIGN_OR_RETURN(StreamInput input, ConfigurePerformer(config, rigs[p], &performers_[p], r));
    inputs.push_back(std::move(input));
    names.push_back(rigs[p].name);
  }
  // Last, so that a bad config hears what is wrong with it, not the load.
  const int64_t adding = static_cast<int64_t>(rigs.size());
  absl::Duration retry_after;
  if (absl::Status admitted = admission_->Admit(scheduler_->Load(), slots_->live() - slots_held_, adding, &retry_after);
      !admitted.ok()) {
    metrics_->RecordStreamAdmission(false, adding);
    context_->AddTrailingMetadata("dtfcn-retry-after-ms", absl::StrCat(absl::ToInt64Milliseconds(retry_after)));
    return admitted;
  }
  metrics_->RecordStreamAdmission(true, adding);
  input_ = CaptureInput(std::move(inputs), std::move(names), limits_.max_chunk_frames);
  buffers_.resize(performers_.size());
  was_empty_.resize(performers_.size());
  want_provisional_ = config.provisional_labels();
  std::vector<std::unique_ptr<StreamSession>> sessions;
  for (const Performer& performer : performers_) {
    sessions.push_back(
        std::make_unique<StreamSession>(performer.served->streaming, config.frame_rate(), performer.flag_unknown,
                                        limits_.max_frames_per_step));
  }
  configured_ = true;
  Enqueue(std::move(ready));
  return sessions;
}

absl::Status StreamReactor::AcceptFrames(const v1::FrameChunk& chunk) {
  for (size_t p = 0; p < buffers_.size(); ++p) was_empty_[p] = buffers_[p].pending.empty();
  RETURN_IF_ERROR(input_.Accept(chunk, &buffers_));
  const absl::Time now = absl::Now();
  for (size_t p = 0; p < buffers_.size(); ++p) {
    if (was_empty_[p] && !buffers_[p].pending.empty()) performers_[p].pending_since = now;
  }
  return absl::OkStatus();
}

void StreamReactor::OnReadDone(bool ok) {
  GrpcCallbackScope callback(this);
  bool wake = false;
  {
    absl::MutexLock lock(&mu_);
    read_in_flight_ = false;
    if (finished_) return;
    last_activity_ = absl::Now();
    if (!ok) {  // the client half-closed: flush the tail
      if (!configured_) {
        FinishOnce(grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "stream ended before a config message"));
        return;
      }
      input_done_ = true;
      wake = true;
    } else if (!configured_) {
      // Guarded: an exception here (bad_alloc) would end the process from a gRPC thread.
      std::vector<std::unique_ptr<StreamSession>> new_sessions;
      absl::Status s = request_.has_config()
                           ? Guarded("stream config", [&]() ABSL_NO_THREAD_SAFETY_ANALYSIS {
                               // mu_ is held: the lambda runs here
                               ASSIGN_OR_RETURN(new_sessions, Configure(request_.config()));
                               return absl::OkStatus();
                             })
                           : absl::InvalidArgumentError("the first message of a stream must be a config");
      if (!s.ok()) {
        FinishOnce(ToGrpcStatus(s));
        return;
      }
      PausePoint("stream.configured");  // the fault tests' slow configuring thread
      // Attached before mu_ is released: once it is, OnWriteDone (of the
      // ready message) or CheckIdle may start the next read, and that read's
      // Wake must reach the scheduler after the sessions do, or the scheduler
      // drops it (a client without sessions has nothing to step) and the
      // frames wait for a wake that may never come.
      scheduler_->Attach(this, std::move(new_sessions));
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
    if (wake && unstepped_since_ == absl::InfiniteFuture()) unstepped_since_ = last_activity_;
  }
  // A wake needs no order beyond "after Attach": outside mu_.
  if (wake) scheduler_->Wake(this);
  {
    absl::MutexLock lock(&mu_);
    MaybeReadMore();
  }
  scheduler_->StartHandedOverWrites();  // any stream's: this is a gRPC thread
}

absl::Status StreamReactor::Guarded(const char* where, absl::FunctionRef<absl::Status()> body) {
  bool threw = false;
  absl::Status status = StatusOfCall(where, body, &threw);
  if (threw) metrics_->RecordInternalError(where);
  return status;
}

void StreamReactor::FeedInput(int p, StreamSession& session) {
  bool more = false;
  {
    absl::MutexLock lock(&mu_);
    Performer& performer = performers_[static_cast<size_t>(p)];
    std::vector<float>& pending = buffers_[static_cast<size_t>(p)].pending;
    if (!pending.empty()) {
      const size_t per_frame = static_cast<size_t>(input_.performer(p).model_joints()) * 3;
      const size_t slice = std::min(pending.size(), static_cast<size_t>(limits_.max_frames_per_step) * per_frame);
      ThrowPoint("stream.feed");  // the fault tests' exception outside the engine's own catch
      session.Push(std::span<const float>(pending.data(), slice));
      pending.erase(pending.begin(), pending.begin() + static_cast<std::ptrdiff_t>(slice));
      performer.fed_since = performer.pending_since;  // the rest arrived no earlier
      more = !pending.empty();
      MaybeReadMore();  // reads may have paused for the engine to catch up
    }
    if (input_done_ && pending.empty() && !session.finished()) session.Finish();
  }
  if (more) scheduler_->Wake(this);  // the next slice in the next step
}

void StreamReactor::AfterStep(int p, StreamSession& session) {
  // Steps are bounded (StepBound::kOneSlice): what a stream's end left to
  // flush goes on in the next step, without new frames to wake it.
  bool flush_left = false;
  {
    absl::MutexLock lock(&mu_);
    if (finished_) return;
    flush_left = session.has_ready_columns();
    StageAfterStep(p, session);
  }
  if (flush_left) scheduler_->Wake(this);  // outside mu_, as every wake
}

void StreamReactor::StageAfterStep(int p, StreamSession& session) {
  StageFinal(p, session);
  Performer& performer = performers_[static_cast<size_t>(p)];
  if (session.done() && !performer.done) {
    performer.done = true;
    if (performer.flag_unknown && performer.final_frames > 0) {
      metrics_->RecordTakeUnknownFraction(performer.served->name,
                                          static_cast<double>(performer.unknown_frames) / performer.final_frames);
    }
    if (std::optional<ScoredSegment> last = performer.runs.Close(session.frames_final())) StageClose(p, *last);
    return;
  }
  MaybeStageProvisional(p, session);
}

// Queues what the step gave; the write itself is started on a gRPC thread
// (StartWrites), which costs the transport far less than starting it here.
bool StreamReactor::StepDone() {
  absl::MutexLock lock(&mu_);
  if (finished_) return false;
  if (!staged_labels_.empty()) {
    if (!multi_) {
      for (v1::LabelUpdate& update : staged_labels_) {
        if (update.final() && JoinQueuedLabels(update)) continue;
        writes_.emplace_back();
        *writes_.back().mutable_labels() = std::move(update);
      }
    } else {
      v1::StreamSegmentResponse& response = writes_.emplace_back();
      for (v1::LabelUpdate& update : staged_labels_) *response.mutable_label_updates()->add_updates() = std::move(update);
    }
    staged_labels_.clear();
  }
  for (v1::StreamSegmentResponse& event : staged_events_) writes_.push_back(std::move(event));
  staged_events_.clear();
  // Input this step left (a slice at a time) has its own wake queued; it
  // starts a new wait.
  unstepped_since_ = HasPendingFrames() ? absl::Now() : absl::InfiniteFuture();
  if (!all_final_ && std::all_of(performers_.begin(), performers_.end(), [](const Performer& p) { return p.done; })) {
    all_final_ = true;
    if (!write_in_flight_ && writes_.empty()) {
      FinishOnce(grpc::Status::OK);
      return false;
    }
  }
  // A write in flight continues with the queue by itself (OnWriteDone).
  if (write_in_flight_ || write_handed_over_ || writes_.empty()) return false;
  write_handed_over_ = true;
  return true;
}

void StreamReactor::StartWrites() {
  absl::MutexLock lock(&mu_);
  write_handed_over_ = false;
  if (!finished_) StartWriteIfIdle();
}

void StreamReactor::Fail(const absl::Status& status) {
  absl::MutexLock lock(&mu_);
  FinishOnce(ToGrpcStatus(status));
}

void StreamReactor::StageFinal(int p, StreamSession& session) {
  Performer& performer = performers_[static_cast<size_t>(p)];
  std::vector<int>& labels = performer.labels;
  std::vector<float>& confidence = performer.confidence;
  std::vector<float>& novelty = performer.novelty;
  std::vector<char>& unknown = performer.unknown;
  const int64_t first = session.TakeFinal(&labels, &confidence, nullptr, &novelty, &unknown);
  if (labels.empty()) return;
  const v1::ModelCard& card = performer.served->servable->card();
  StageLabels(p, first, labels, confidence, novelty, unknown, /*final=*/true);
  for (size_t i = 0; i < labels.size(); ++i) {
    const int64_t frame = first + static_cast<int64_t>(i);
    const int label = SegmentLabel(labels[i], !unknown.empty() && unknown[i], card.label_names_size());
    if (std::optional<ScoredSegment> closed = performer.runs.Add(frame, label, confidence[i])) StageClose(p, *closed);
    if (performer.runs.opened()) {
      performer.run_start = buffers_[static_cast<size_t>(p)].frames.ToStream(frame);
      v1::StreamSegmentResponse open;
      open.mutable_event()->set_kind(v1::SegmentEvent::OPEN);
      open.mutable_event()->set_performer(p);
      open.mutable_event()->mutable_segment()->set_label(SegmentLabelName(card, label));
      open.mutable_event()->mutable_segment()->set_start_frame(performer.run_start);
      staged_events_.push_back(std::move(open));
    }
  }
  // The last frame stays mapped: the open run may end right after it.
  buffers_[static_cast<size_t>(p)].frames.DropBefore(first + static_cast<int64_t>(labels.size()) - 1);
  const int64_t n = static_cast<int64_t>(labels.size());
  metrics_->AddFramesSegmented(performer.served->name, performer.served->version, n);
  performer.final_frames += n;
  if (performer.flag_unknown) {
    int64_t unknown_frames = 0;
    for (char u : unknown) unknown_frames += u != 0;
    performer.unknown_frames += unknown_frames;
    metrics_->AddUnknownFrames(performer.served->name, performer.served->version, n, unknown_frames,
                               HeldOutUnknownFraction(card));
  }
  if (performer.fed_since != absl::InfiniteFuture()) {
    metrics_->RecordFinalLabelDelay(absl::ToDoubleSeconds(absl::Now() - performer.fed_since));
  }
}

// Provisional labels cost a receptive-field window of work, so they go out
// at a bounded rate, and not while the client is behind on reading.
void StreamReactor::MaybeStageProvisional(int p, const StreamSession& session) {
  if (!want_provisional_ || session.finished() || session.frames_final() == session.frames_received()) return;
  if (static_cast<int>(writes_.size()) >= limits_.max_pending_writes) return;
  Performer& performer = performers_[static_cast<size_t>(p)];
  const absl::Time now = absl::Now();
  if (now - performer.last_provisional < limits_.provisional_interval) return;
  performer.last_provisional = now;
  const absl::StatusOr<int64_t> first =
      session.Provisional(&performer.labels, &performer.confidence, &performer.novelty, &performer.unknown);
  if (!first.ok()) return FinishOnce(ToGrpcStatus(first.status()));
  StageLabels(p, *first, performer.labels, performer.confidence, performer.novelty, performer.unknown,
              /*final=*/false);
}

void StreamReactor::StageLabels(int p, int64_t first, const std::vector<int>& labels,
                                const std::vector<float>& confidence, const std::vector<float>& novelty,
                                const std::vector<char>& unknown, bool final) {
  const Performer& performer = performers_[static_cast<size_t>(p)];
  const v1::ModelCard& card = performer.served->servable->card();
  buffers_[static_cast<size_t>(p)].frames.ForEachRun(
      first, static_cast<int64_t>(labels.size()),
      [&](int64_t offset, int64_t stream_first, int64_t count) ABSL_NO_THREAD_SAFETY_ANALYSIS {
        v1::LabelUpdate& u = staged_labels_.emplace_back();  // mu_ is held: the lambda runs here
        u.set_first_frame(stream_first);
        u.set_final(final);
        if (multi_) u.set_performer(p);
        for (int64_t i = offset; i < offset + count; ++i) {
          u.add_labels(card.label_names(labels[static_cast<size_t>(i)]));
          u.add_confidences(confidence[static_cast<size_t>(i)]);
          if (!novelty.empty()) u.add_novelty(novelty[static_cast<size_t>(i)]);
          if (!unknown.empty()) u.add_unknown(unknown[static_cast<size_t>(i)] != 0);
        }
      });
}

// Final labels that directly follow the last update still queued (not the
// one being written) join it: a client that reads slower than steps come
// gets fewer, larger messages, in the same order. Up to a size, so that
// the count of queued messages still bounds what a slow reader makes us hold.
bool StreamReactor::JoinQueuedLabels(v1::LabelUpdate& update) {
  constexpr int kMaxLabelsPerUpdate = 256;
  if (writes_.size() <= 1 || !writes_.back().has_labels()) return false;
  v1::LabelUpdate* last = writes_.back().mutable_labels();
  if (!last->final() || last->first_frame() + last->labels_size() != update.first_frame() ||
      last->labels_size() + update.labels_size() > kMaxLabelsPerUpdate) {
    return false;
  }
  last->mutable_labels()->MergeFrom(update.labels());
  last->mutable_confidences()->MergeFrom(update.confidences());
  last->mutable_novelty()->MergeFrom(update.novelty());
  last->mutable_unknown()->MergeFrom(update.unknown());
  return true;
}

void StreamReactor::CheckIdle(absl::Time now) {
  bool wake = false;
  {
    absl::MutexLock lock(&mu_);
    if (finished_) return;
    // A safety net: a stream with frames waiting, or half-closed and not
    // final, is stepped again, and a read that back-pressure paused is
    // started again. Every wake-up should have come already; input that
    // waited a whole check is counted, as a lost wake-up would be.
    if (configured_ && !all_final_) {
      wake = HasPendingFrames() || input_done_;
      if (wake && now - unstepped_since_ >= kStreamIdleCheckInterval) {
        metrics_->RecordStreamIdleRescue();
        unstepped_since_ = now;
      }
    }
    MaybeReadMore();
    if (!input_done_ && now - last_activity_ >= limits_.idle_timeout) {
      FinishOnce(grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                              absl::StrCat("no message read or written for ", absl::FormatDuration(limits_.idle_timeout),
                                           " (the server's --stream_idle_seconds)")));
      return;
    }
  }
  if (wake) scheduler_->Wake(this);
}

bool StreamReactor::HasPendingFrames() const {
  for (const PerformerBuffer& buffer : buffers_) {
    if (!buffer.pending.empty()) return true;
  }
  return false;
}

void StreamReactor::Stop() {
  absl::MutexLock lock(&mu_);
  FinishOnce(grpc::Status(grpc::StatusCode::UNAVAILABLE,
                          "the server is shutting down and its grace period ended; reconnect elsewhere"));
}

void StreamReactor::StageClose(int p, const ScoredSegment& segment) {
  const Performer& performer = performers_[static_cast<size_t>(p)];
  v1::StreamSegmentResponse close;
  close.mutable_event()->set_kind(v1::SegmentEvent::CLOSE);
  close.mutable_event()->set_performer(p);
  v1::Segment* s = close.mutable_event()->mutable_segment();
  s->set_label(SegmentLabelName(performer.served->servable->card(), segment.span.label));
  s->set_start_frame(performer.run_start);
  s->set_end_frame(buffers_[static_cast<size_t>(p)].frames.ToStream(segment.span.end - 1) + 1);
  s->set_confidence(static_cast<float>(segment.confidence));
  staged_events_.push_back(std::move(close));
}

void StreamReactor::Enqueue(v1::StreamSegmentResponse response) {
  writes_.push_back(std::move(response));
  StartWriteIfIdle();
}

void StreamReactor::StartWriteIfIdle() {
  if (write_in_flight_ || writes_.empty()) return;
  write_in_flight_ = true;
  BeforeGrpcOperation(this);
  StartWrite(&writes_.front());
}

void StreamReactor::OnWriteDone(bool ok) {
  GrpcCallbackScope callback(this);
  {
    absl::MutexLock lock(&mu_);
    write_in_flight_ = false;
    last_activity_ = absl::Now();
    if (!ok) {
      FinishOnce(grpc::Status(grpc::StatusCode::UNAVAILABLE, "the client stopped reading"));
      return;
    }
    writes_.pop_front();
    if (!writes_.empty()) {
      StartWriteIfIdle();
    } else if (all_final_) {
      FinishOnce(grpc::Status::OK);
    }
    MaybeReadMore();
  }
  scheduler_->StartHandedOverWrites();  // any stream's: this is a gRPC thread
}

void StreamReactor::MaybeReadMore() {
  if (finished_ || input_done_ || read_in_flight_) return;
  // Back-pressure both ways: a client that does not read, or a server behind
  // on computing, stops our reads, and HTTP/2 flow control then stops the client.
  if (static_cast<int>(writes_.size()) >= limits_.max_pending_writes) return;
  for (int p = 0; p < input_.num_performers(); ++p) {
    const size_t per_frame = static_cast<size_t>(input_.performer(p).model_joints()) * 3;
    const size_t pending = buffers_[static_cast<size_t>(p)].pending.size();
    if (per_frame > 0 && static_cast<int64_t>(pending / per_frame) >= limits_.max_pending_frames) return;
  }
  read_in_flight_ = true;
  BeforeGrpcOperation(this);
  StartRead(&request_);
}

void StreamReactor::FinishOnce(const grpc::Status& status) {
  if (finished_) return;
  finished_ = true;
  // The slot frees with the final status, so a client that saw its stream
  // end can open the next one at once (OnDone may come later).
  if (slots_held_ > 0) {
    for (; slots_held_ > 0; --slots_held_) slots_->Release(host_);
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

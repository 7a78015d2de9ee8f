// One StreamSegment call: a config message, then frame chunks; final labels
// and segment events go back as soon as the engine has them. A capture of
// several performers is one engine session per performer, their labels of
// a step in one message. Reads pause while too many responses wait to be
// written, so a slow reader cannot make the server buffer without bound.
#ifndef DTFCN_SERVER_SEGMENTER_STREAM_REACTOR_H_
#define DTFCN_SERVER_SEGMENTER_STREAM_REACTOR_H_

#include <deque>
#include <memory>

#include "absl/base/thread_annotations.h"
#include "absl/functional/function_ref.h"
#include "absl/synchronization/mutex.h"
#include "dtfcn/v1/segmenter.grpc.pb.h"
#include "model/io/labels.h"
#include "model/repository/repository.h"
#include "server/common/metrics.h"
#include "server/segmenter/capture_input.h"
#include "server/segmenter/session_slots.h"
#include "server/segmenter/stream_admission.h"
#include "server/segmenter/stream_scheduler.h"

namespace dtfcn::server {

struct StreamLimits {
  int max_sessions = 2000;
  int max_sessions_per_host = 0;  // 0: no limit per client host
  int max_pending_writes = 64;
  int64_t max_chunk_frames = 1 << 16;
  // Performers in one multi-performer stream (each also takes a session slot).
  int max_performers = 128;
  // Frames received but not yet taken by the engine before reads pause.
  int64_t max_pending_frames = 1024;
  // Frames one step takes from a session: a session catching up is fed in
  // slices, so the engine's per-layer buffers (and a step's batch) stay a few
  // slices big instead of growing with the backlog.
  int64_t max_frames_per_step = 64;
  // A session with no message read or written for this long ends with DEADLINE_EXCEEDED.
  absl::Duration idle_timeout = absl::Seconds(60);
  // Provisional labels (when asked for) at most this often per session.
  absl::Duration provisional_interval = absl::Milliseconds(100);
  // New sessions are refused while the measured load says they would make
  // the admitted ones lag (stream_admission.h; SegmenterService holds the StreamAdmission).
  StreamAdmissionOptions admission;
};

class StreamReactor final : public grpc::ServerBidiReactor<v1::StreamSegmentRequest, v1::StreamSegmentResponse>,
                            public StreamClient {
 public:
  // Starts the call. The reactor owns itself until OnDone(); the scheduler
  // shares that ownership while it knows the session, so a step may finish
  // with a reactor whose call has ended.
  static StreamReactor* Start(grpc::CallbackServerContext* context, ModelRepository* repository,
                              StreamScheduler* scheduler, ServerMetrics* metrics, SessionSlots* slots,
                              StreamAdmission* admission, StreamLimits limits);

  void OnReadDone(bool ok) override;
  void OnWriteDone(bool ok) override;
  void OnCancel() override;
  void OnDone() override;

  void FeedInput(int performer, StreamSession& session) override;
  void AfterStep(int performer, StreamSession& session) override;
  bool StepDone() override;
  void StartWrites() override;
  void Fail(const absl::Status& status) override;
  void CheckIdle(absl::Time now) override;
  void Stop() override;

 private:
  StreamReactor(grpc::CallbackServerContext* context, ModelRepository* repository, StreamScheduler* scheduler,
                ServerMetrics* metrics, SessionSlots* slots, StreamAdmission* admission, StreamLimits limits);
  // One performer of the capture (the only one of a one-performer stream).
  struct Performer {
    std::shared_ptr<const ServedVersion> served;
    bool flag_unknown = false;  // the session labels unknown frames
    absl::Time pending_since;   // arrival of the oldest frame not yet pushed
    absl::Time fed_since = absl::InfiniteFuture();  // ... of the last input pushed
    bool done = false;           // every final label taken, the stream finished
    int64_t final_frames = 0;    // frames given final labels
    int64_t unknown_frames = 0;  // ... of them unknown
    absl::Time last_provisional = absl::InfinitePast();
    SegmentTracker runs;        // the open run of one label, for segment events
    int64_t run_start = 0;      // the stream frame the open run starts at
    // Scratch for the labels a step takes: TakeFinal swaps buffers with
    // these, so in a steady stream neither side allocates.
    std::vector<int> labels;
    std::vector<float> confidence, novelty;
    std::vector<char> unknown;
  };

  // Takes a slot, registers with the scheduler, starts the first read.
  void Begin();
  // The sessions of a valid config (one per performer), or its error.
  absl::StatusOr<std::vector<std::unique_ptr<StreamSession>>> Configure(const v1::StreamConfig& config)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Resolves one performer's model and rig; its StreamReady into `ready`.
  absl::StatusOr<StreamInput> ConfigurePerformer(const v1::StreamConfig& config, const PerformerRig& rig,
                                                 Performer* performer, v1::StreamReady* ready)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // `body` with an exception it lets out turned into INTERNAL naming `where`, counted.
  absl::Status Guarded(const char* where, absl::FunctionRef<absl::Status()> body);
  absl::Status AcceptFrames(const v1::FrameChunk& chunk) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Queues a response and starts writing it (on a gRPC thread).
  void Enqueue(v1::StreamSegmentResponse response) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Starts the first queued write if none is in flight.
  void StartWriteIfIdle() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void FinishOnce(const grpc::Status& status) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void MaybeReadMore() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Some performer has frames not yet pushed into its session.
  bool HasPendingFrames() const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void StageClose(int p, const ScoredSegment& segment) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // AfterStep under mu_: the step's final labels, a performer's end, provisional labels.
  void StageAfterStep(int p, StreamSession& session) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void StageFinal(int p, StreamSession& session) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void MaybeStageProvisional(int p, const StreamSession& session) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // LabelUpdates of the performer's consecutive frames from `first` (its own
  // frames), one per run of them consecutive in the stream, into staged_labels_.
  // `novelty` and `unknown` are empty, or one per label.
  void StageLabels(int p, int64_t first, const std::vector<int>& labels, const std::vector<float>& confidence,
                   const std::vector<float>& novelty, const std::vector<char>& unknown, bool final)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Moves one-performer final labels into the last queued update when they follow it.
  bool JoinQueuedLabels(v1::LabelUpdate& update) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  grpc::CallbackServerContext* context_;
  ModelRepository* repository_;
  StreamScheduler* scheduler_;
  ServerMetrics* metrics_;
  SessionSlots* slots_;
  StreamAdmission* admission_;
  const std::string host_;  // the client's, for its slots
  const StreamLimits limits_;
  int slots_held_ ABSL_GUARDED_BY(mu_) = 0;  // of *slots_, until FinishOnce: one per performer
  bool registered_ = false;
  std::shared_ptr<StreamReactor> self_;  // from Start() to OnDone()

  v1::StreamSegmentRequest request_;  // the read in flight
  // Guards everything below. Taken by gRPC's callbacks and by the
  // scheduler's calls (FeedInput/AfterStep/StepDone/CheckIdle/Stop/Fail);
  // held only for bookkeeping, never across a step. Before SessionSlots' lock
  // and the scheduler's queue lock (Attach is queued under it).
  absl::Mutex mu_;
  bool configured_ ABSL_GUARDED_BY(mu_) = false;
  bool multi_ ABSL_GUARDED_BY(mu_) = false;  // StreamConfig.performers lists the performers
  CaptureInput input_ ABSL_GUARDED_BY(mu_);
  std::vector<char> was_empty_ ABSL_GUARDED_BY(mu_);  // scratch of AcceptFrames, per performer
  std::vector<Performer> performers_ ABSL_GUARDED_BY(mu_);
  // Per performer: frames not yet pushed, and their stream frames.
  std::vector<PerformerBuffer> buffers_ ABSL_GUARDED_BY(mu_);
  // What the steps since the last StepDone gave, sent by it: label updates
  // (final, then provisional), then segment events.
  std::vector<v1::LabelUpdate> staged_labels_ ABSL_GUARDED_BY(mu_);
  std::vector<v1::StreamSegmentResponse> staged_events_ ABSL_GUARDED_BY(mu_);
  bool want_provisional_ ABSL_GUARDED_BY(mu_) = false;
  bool input_done_ ABSL_GUARDED_BY(mu_) = false;
  bool read_in_flight_ ABSL_GUARDED_BY(mu_) = false;
  std::deque<v1::StreamSegmentResponse> writes_ ABSL_GUARDED_BY(mu_);
  bool write_in_flight_ ABSL_GUARDED_BY(mu_) = false;
  bool write_handed_over_ ABSL_GUARDED_BY(mu_) = false;  // StepDone left the scheduler a write to start
  bool finished_ ABSL_GUARDED_BY(mu_) = false;
  bool all_final_ ABSL_GUARDED_BY(mu_) = false;
  absl::Time last_activity_ ABSL_GUARDED_BY(mu_);  // a message read or written
  // Arrival of the oldest input (frames, the half-close) no step has seen yet.
  absl::Time unstepped_since_ ABSL_GUARDED_BY(mu_) = absl::InfiniteFuture();
};

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_SEGMENTER_STREAM_REACTOR_H_

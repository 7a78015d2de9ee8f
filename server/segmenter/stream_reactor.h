// One StreamSegment call: a config message, then frame chunks; final labels
// and segment events go back as soon as the engine has them. Reads pause
// while too many responses wait to be written, so a slow reader cannot make
// the server buffer without bound.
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
#include "server/segmenter/session_slots.h"
#include "server/segmenter/stream_input.h"
#include "server/segmenter/stream_scheduler.h"

namespace dtfcn::server {

struct StreamLimits {
  int max_sessions = 2000;
  int max_sessions_per_host = 0;  // 0: no limit per client host
  int max_pending_writes = 64;
  int64_t max_chunk_frames = 1 << 16;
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
};

class StreamReactor final : public grpc::ServerBidiReactor<v1::StreamSegmentRequest, v1::StreamSegmentResponse>,
                            public StreamClient {
 public:
  // Starts the call. The reactor owns itself until OnDone(); the scheduler
  // shares that ownership while it knows the session, so a step may finish
  // with a reactor whose call has ended.
  static StreamReactor* Start(grpc::CallbackServerContext* context, ModelRepository* repository,
                              StreamScheduler* scheduler, ServerMetrics* metrics, SessionSlots* slots,
                              StreamLimits limits);

  void OnReadDone(bool ok) override;
  void OnWriteDone(bool ok) override;
  void OnCancel() override;
  void OnDone() override;

  void FeedInput(StreamSession& session) override;
  void AfterStep(StreamSession& session) override;
  void Fail(const absl::Status& status) override;
  void CheckIdle(absl::Time now) override;
  void Stop() override;

 private:
  StreamReactor(grpc::CallbackServerContext* context, ModelRepository* repository, StreamScheduler* scheduler,
                ServerMetrics* metrics, SessionSlots* slots, StreamLimits limits);
  // Takes a slot, registers with the scheduler, starts the first read.
  void Begin();
  absl::Status Configure(const v1::StreamConfig& config) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // `body` with an exception it lets out turned into INTERNAL naming `where`, counted.
  absl::Status Guarded(const char* where, absl::FunctionRef<absl::Status()> body);
  absl::Status AcceptFrames(const v1::FrameChunk& chunk) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void Enqueue(v1::StreamSegmentResponse response) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void FinishOnce(const grpc::Status& status) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void MaybeReadMore() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void SendClose(const ScoredSegment& segment) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void SendFinal(StreamSession& session) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void MaybeSendProvisional(const StreamSession& session) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // One LabelUpdate of consecutive frames from `first`.
  // `novelty` and `unknown` are empty, or one per label.
  void EnqueueLabels(int64_t first, const std::vector<int>& labels, const std::vector<float>& confidence,
                     const std::vector<float>& novelty, const std::vector<char>& unknown, bool final)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  grpc::CallbackServerContext* context_;
  ModelRepository* repository_;
  StreamScheduler* scheduler_;
  ServerMetrics* metrics_;
  SessionSlots* slots_;
  const std::string host_;  // the client's, for its slot
  const StreamLimits limits_;
  bool counted_ ABSL_GUARDED_BY(mu_) = false;  // holds a slot of *slots_ until FinishOnce
  bool registered_ = false;
  std::shared_ptr<StreamReactor> self_;  // from Start() to OnDone()

  v1::StreamSegmentRequest request_;  // the read in flight
  // Guards everything below. Taken by gRPC's callbacks and by the
  // scheduler's calls (FeedInput/AfterStep/CheckIdle/Stop/Fail); held only
  // for bookkeeping, never across a step. Before SessionSlots' lock.
  absl::Mutex mu_;
  std::shared_ptr<const ServedVersion> served_ ABSL_GUARDED_BY(mu_);
  StreamInput input_ ABSL_GUARDED_BY(mu_);
  std::vector<float> pending_ ABSL_GUARDED_BY(mu_);  // model-order positions not yet pushed
  absl::Time pending_since_ ABSL_GUARDED_BY(mu_);  // arrival of the oldest frame in pending_
  absl::Time fed_since_ ABSL_GUARDED_BY(mu_) = absl::InfiniteFuture();  // ... of the last input pushed
  bool input_done_ ABSL_GUARDED_BY(mu_) = false;
  bool read_in_flight_ ABSL_GUARDED_BY(mu_) = false;
  std::deque<v1::StreamSegmentResponse> writes_ ABSL_GUARDED_BY(mu_);
  bool write_in_flight_ ABSL_GUARDED_BY(mu_) = false;
  bool finished_ ABSL_GUARDED_BY(mu_) = false;
  bool all_final_ ABSL_GUARDED_BY(mu_) = false;
  absl::Time last_activity_ ABSL_GUARDED_BY(mu_);  // a message read or written
  bool want_provisional_ ABSL_GUARDED_BY(mu_) = false;
  bool flag_unknown_ ABSL_GUARDED_BY(mu_) = false;  // the session labels unknown frames
  int64_t final_frames_ ABSL_GUARDED_BY(mu_) = 0;    // input frames given final labels
  int64_t unknown_frames_ ABSL_GUARDED_BY(mu_) = 0;  // ... of them unknown
  absl::Time last_provisional_ ABSL_GUARDED_BY(mu_) = absl::InfinitePast();
  // The open run of one label, for segment events.
  SegmentTracker runs_ ABSL_GUARDED_BY(mu_);
};

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_SEGMENTER_STREAM_REACTOR_H_

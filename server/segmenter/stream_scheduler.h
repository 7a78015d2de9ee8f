// Runs the streaming engine for every live session on one owned thread,
// batching all sessions of a model version into one AdvanceSessions() step,
// so that sessions never hold a thread of their own and no gRPC callback
// blocks. The threading rule of the server (docs/architecture.md): reactors
// only hand work over — every public call below appends a command to a queue
// under a short-held lock and returns — and the scheduler thread alone owns
// the sessions, so no lock is held across a step. Clients are
// reference-counted: a reactor that ends mid-step stays alive until the
// scheduler lets go of it. Large steps are shared with persistent helper
// threads; the scheduler thread also checks idle sessions a few times a second.
// The writes a step leaves are handed back to gRPC's threads to start
// (kWriteHandOverGrace).
#ifndef DTFCN_SERVER_SEGMENTER_STREAM_SCHEDULER_H_
#define DTFCN_SERVER_SEGMENTER_STREAM_SCHEDULER_H_

#include <atomic>
#include <memory>
#include <span>
#include <thread>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "model/stream/stream_engine.h"
#include "server/common/metrics.h"
#include "server/common/work_pool.h"
#include "server/segmenter/stream_admission.h"

namespace dtfcn::server {

// What a stream hands the scheduler: frames to push into each of its engine
// sessions (one per performer of the capture), whether the stream ended, and
// callbacks that receive the sessions after the step. Calls for one session
// never overlap; calls for two sessions of one client may (a split step),
// so a client guards its state.
class StreamClient {
 public:
  virtual ~StreamClient() = default;
  // Before a step: move pending input into the session of `performer`.
  virtual void FeedInput(int performer, StreamSession& session) = 0;
  // After the step, per session.
  virtual void AfterStep(int performer, StreamSession& session) = 0;
  // After every session of the client has had AfterStep in this step, on
  // the scheduler thread: queue what the step gave (one message for all
  // performers). True if a write is left to start: the scheduler hands it
  // to StartWrites() on a gRPC thread.
  virtual bool StepDone() = 0;
  // Starts the write StepDone() left, on a gRPC thread (the scheduler's own
  // if no gRPC thread came by within the grace, kWriteHandOverGrace).
  virtual void StartWrites() = 0;
  // The step failed (INTERNAL, with the reason): the session is lost; end the call.
  virtual void Fail(const absl::Status& status) = 0;
  // Every kStreamIdleCheckInterval, whether or not the client has a session yet.
  virtual void CheckIdle(absl::Time now) = 0;
  // The server stops: end the call now.
  virtual void Stop() = 0;
};

inline constexpr absl::Duration kStreamIdleCheckInterval = absl::Milliseconds(250);

// A write a step leaves is started by the next gRPC callback of any stream,
// or by the scheduler itself after this long. Why not at once: a write
// started off gRPC's threads completes with a wake-up of one of them, which
// nearly doubled the transport's cost per message (tests/bench/README.md,
// "Who starts a write"); a gRPC thread comes by within a fraction of a
// millisecond whenever there is load to save.
inline constexpr absl::Duration kWriteHandOverGrace = absl::Milliseconds(1);

struct StreamSchedulerOptions {
  // > 1 splits large steps (many sessions of one version) across that many
  // threads: the scheduler's plus threads - 1 persistent helpers.
  int threads = 1;
  // Steps start at most this often; input arriving meanwhile joins the next
  // one. A step's cost is mostly fixed per layer until it holds a few dozen
  // sessions, so gathering for a few milliseconds buys most of the engine's
  // batched throughput for that much label delay. Zero: step on every wake.
  absl::Duration step_interval = absl::Milliseconds(1);
  // How long a write a step leaves waits for a gRPC thread before the
  // scheduler starts it itself.
  absl::Duration write_hand_over_grace = kWriteHandOverGrace;
};

class StreamScheduler {
 public:
  // `metrics` (may be null) gets the size of every batched step.
  explicit StreamScheduler(StreamSchedulerOptions options = {}, ServerMetrics* metrics = nullptr);
  ~StreamScheduler();  // releases every client still registered

  // Registers a client (for idle checks and Stop); the scheduler keeps a
  // reference until Remove().
  void Add(std::shared_ptr<StreamClient> client);
  // Gives a registered client its engine sessions, one per performer (in
  // its order); steps start with Wake(). A Wake queued before the Attach is
  // dropped (there is nothing to step yet), so a client attaches before
  // anything can wake it.
  void Attach(StreamClient* client, std::vector<std::unique_ptr<StreamSession>> sessions);
  // The client ends: no call reaches it after the scheduler has seen this.
  void Remove(StreamClient* client);
  // Asks for a step of this client's sessions soon (after new input or Finish).
  void Wake(StreamClient* client);
  // Starts every write the steps left (StreamClient::StartWrites); gRPC's
  // threads call it at the end of their stream callbacks. Any thread; cheap
  // when there is none.
  void StartHandedOverWrites();
  // Calls Stop() on every registered client.
  void StopAll();
  // The load measured over the last full window (half a second); any thread.
  StreamLoad Load() const;

 private:
  struct Command {
    enum Kind { kAdd, kAttach, kWake, kRemove } kind;
    StreamClient* key;
    std::shared_ptr<StreamClient> client;                // kAdd
    std::vector<std::unique_ptr<StreamSession>> sessions;  // kAttach
    absl::Time at;                                         // kWake: when asked
  };
  struct Entry {
    std::shared_ptr<StreamClient> client;
    std::vector<std::unique_ptr<StreamSession>> sessions;  // empty until Attach()
    bool wanted = false;                                   // in the step being gathered
    absl::Time woken_at;                                   // the first wake of that step
    int64_t window = -1;                                   // the last load window it stepped in
  };
  // One session of a step: whose, and which of its performers.
  struct Stepped {
    StreamClient* client;
    int performer;
  };
  void Loop();
  // Applies commands in order; the clients woken, once each, into `woken`.
  void Apply(std::vector<Command>& commands, std::vector<StreamClient*>* woken);
  void Step(const std::vector<StreamClient*>& woken);
  // Advances one model version's sessions, split over the helpers when large.
  void AdvanceGroup(std::span<const Stepped> stepped, std::span<StreamSession* const> sessions);
  // Queues clients with a write to start for gRPC's threads.
  void HandOver(std::vector<std::shared_ptr<StreamClient>> writers);
  // When the scheduler starts the handed-over writes itself (InfiniteFuture: none waiting).
  absl::Time HandOverDeadline();
  // Closes the load window when it is due: publishes what it measured.
  void MaybeCloseLoadWindow(absl::Time now);

  const int threads_;
  const absl::Duration step_interval_;
  const absl::Duration write_hand_over_grace_;
  ServerMetrics* const metrics_;
  WorkPool helpers_;  // threads_ - 1 threads

  // The only lock callers take; never held while calling a client.
  absl::Mutex queue_mu_;
  std::vector<Command> commands_ ABSL_GUARDED_BY(queue_mu_);
  bool stop_all_ ABSL_GUARDED_BY(queue_mu_) = false;
  bool exit_ ABSL_GUARDED_BY(queue_mu_) = false;

  // Clients with a write to start, and when the first of them was handed
  // over (InfiniteFuture: none). A leaf lock, like queue_mu_.
  absl::Mutex writes_mu_;
  std::vector<std::shared_ptr<StreamClient>> handed_over_ ABSL_GUARDED_BY(writes_mu_);
  absl::Time handed_over_since_ ABSL_GUARDED_BY(writes_mu_) = absl::InfiniteFuture();
  std::atomic<bool> any_handed_over_{false};  // handed_over_ is not empty: the lock-free check

  // Parts of a split step still running on helpers.
  absl::Mutex parts_mu_;
  size_t parts_left_ ABSL_GUARDED_BY(parts_mu_) = 0;

  // The last full window's load.
  mutable absl::Mutex load_mu_;
  StreamLoad load_ ABSL_GUARDED_BY(load_mu_);

  // The scheduler thread's own: no lock.
  absl::flat_hash_map<StreamClient*, Entry> entries_;
  // The load window being measured.
  int64_t window_id_ = 0;
  absl::Time window_start_ = absl::Now();
  absl::Duration window_busy_, window_backlog_;
  int64_t window_sessions_ = 0, window_warm_sessions_ = 0;
  double busy_per_session_ = 0;
  absl::Duration window_cpu_start_;  // the process's CPU time at window_start_
  const int cores_;                  // the process may run on
  std::thread thread_;
};

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_SEGMENTER_STREAM_SCHEDULER_H_

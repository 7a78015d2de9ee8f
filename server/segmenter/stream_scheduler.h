// Runs the streaming engine for every live session on one thread, batching
// all sessions of a model version into one AdvanceSessions() step, so that
// sessions never hold a thread of their own and no gRPC callback blocks.
// The same thread checks idle sessions a few times a second; large steps
// are shared with helper threads.
#ifndef DTFCN_SERVER_SEGMENTER_STREAM_SCHEDULER_H_
#define DTFCN_SERVER_SEGMENTER_STREAM_SCHEDULER_H_

#include <functional>
#include <memory>
#include <thread>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "model/stream/stream_engine.h"
#include "server/common/metrics.h"

namespace dtfcn::server {

// What a session hands the scheduler: frames to push, whether the stream
// ended, and a callback that receives the engine session after the step.
// Every call comes on the scheduler thread.
class StreamClient {
 public:
  virtual ~StreamClient() = default;
  // Before a step: move pending input into `session`.
  virtual void FeedInput(StreamSession& session) = 0;
  // After the step.
  virtual void AfterStep(StreamSession& session) = 0;
  // The step failed (INTERNAL, with the reason): the session is lost; end the call.
  virtual void Fail(const absl::Status& status) = 0;
  // A few times a second, whether or not the client has a session yet.
  virtual void CheckIdle(absl::Time now) = 0;
  // The server stops: end the call now.
  virtual void Stop() = 0;
};

class StreamScheduler {
 public:
  // `threads` > 1 splits large steps (many sessions of one version) across
  // that many threads, each advancing its share of the sessions.
  // `metrics` (may be null) gets the size of every batched step.
  explicit StreamScheduler(int threads = 1, ServerMetrics* metrics = nullptr);
  ~StreamScheduler();

  // Registers a client (for idle checks and Stop); `client` must outlive Remove().
  void Add(StreamClient* client);
  // Gives a registered client its engine session; steps start with Wake().
  void Attach(StreamClient* client, std::unique_ptr<StreamSession> session);
  void Remove(StreamClient* client);
  // Asks for a step of this client's session soon (after new input or Finish).
  void Wake(StreamClient* client);
  // Calls Stop() on every registered client.
  void StopAll();

 private:
  struct Entry {
    std::unique_ptr<StreamSession> session;  // null until Attach()
    bool wanted = false;
  };
  void Loop();
  void Step(const std::vector<StreamClient*>& woken) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  const int threads_;
  ServerMetrics* const metrics_;

  // Wake() is called for every message received, so it takes only this
  // short-held lock, never the one held across a step.
  absl::Mutex wake_mu_;
  std::vector<StreamClient*> woken_ ABSL_GUARDED_BY(wake_mu_);
  bool stop_all_ ABSL_GUARDED_BY(wake_mu_) = false;
  bool exit_ ABSL_GUARDED_BY(wake_mu_) = false;

  // Held across a step, so that Remove() waits for it. Lock order: this
  // before a client's own lock (StreamReactor::mu_, taken in the client
  // calls above), which comes before SessionSlots'. Never nested with wake_mu_.
  absl::Mutex mu_;
  absl::flat_hash_map<StreamClient*, Entry> entries_ ABSL_GUARDED_BY(mu_);
  std::thread thread_;
};

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_SEGMENTER_STREAM_SCHEDULER_H_

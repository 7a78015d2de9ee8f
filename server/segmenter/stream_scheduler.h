// Runs the streaming engine for every live session on one thread, batching
// all sessions of a model version into one AdvanceSessions() step, so that
// sessions never hold a thread of their own and no gRPC callback blocks.
// The same thread checks idle sessions a few times a second.
#ifndef DTFCN_SERVER_SEGMENTER_STREAM_SCHEDULER_H_
#define DTFCN_SERVER_SEGMENTER_STREAM_SCHEDULER_H_

#include <functional>
#include <memory>
#include <thread>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "model/stream/stream_engine.h"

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
  // A few times a second, whether or not the client has a session yet.
  virtual void CheckIdle(absl::Time now) = 0;
  // The server stops: end the call now.
  virtual void Stop() = 0;
};

class StreamScheduler {
 public:
  StreamScheduler();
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
  void Loop();
  void Step() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  struct Entry {
    StreamClient* client;
    std::unique_ptr<StreamSession> session;  // null until Attach()
    bool wanted = false;
  };
  absl::Mutex mu_;  // guards everything below; held across a step so Remove() waits for it
  std::vector<Entry> entries_ ABSL_GUARDED_BY(mu_);
  bool any_wanted_ ABSL_GUARDED_BY(mu_) = false;
  bool stop_all_ ABSL_GUARDED_BY(mu_) = false;
  bool exit_ ABSL_GUARDED_BY(mu_) = false;
  std::thread thread_;
};

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_SEGMENTER_STREAM_SCHEDULER_H_

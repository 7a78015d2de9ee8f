// Runs the streaming engine for every live session on one thread, batching
// all sessions of a model version into one AdvanceSessions() step, so that
// sessions never hold a thread of their own and no gRPC callback blocks.
#ifndef DTFCN_SERVER_SEGMENTER_STREAM_SCHEDULER_H_
#define DTFCN_SERVER_SEGMENTER_STREAM_SCHEDULER_H_

#include <functional>
#include <memory>
#include <thread>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/synchronization/mutex.h"
#include "model/stream/stream_engine.h"

namespace dtfcn::server {

// What a session hands the scheduler: frames to push, whether the stream
// ended, and a callback that receives the engine session after the step.
class StreamClient {
 public:
  virtual ~StreamClient() = default;
  // Called on the scheduler thread before a step: move pending input into `session`.
  virtual void FeedInput(StreamSession& session) = 0;
  // Called on the scheduler thread after the step.
  virtual void AfterStep(StreamSession& session) = 0;
};

class StreamScheduler {
 public:
  StreamScheduler();
  ~StreamScheduler();

  // Registers a session; `client` must outlive Remove().
  void Add(StreamClient* client, std::unique_ptr<StreamSession> session);
  void Remove(StreamClient* client);
  // Asks for a step of this client's session soon (after new input or Finish).
  void Wake(StreamClient* client);

 private:
  void Loop();
  struct Entry {
    StreamClient* client;
    std::unique_ptr<StreamSession> session;
    bool wanted = false;
  };
  absl::Mutex mu_;  // guards entries_, stop_; held across a step so Remove() waits for it
  std::vector<Entry> entries_ ABSL_GUARDED_BY(mu_);
  bool any_wanted_ ABSL_GUARDED_BY(mu_) = false;
  bool stop_ ABSL_GUARDED_BY(mu_) = false;
  std::thread thread_;
};

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_SEGMENTER_STREAM_SCHEDULER_H_

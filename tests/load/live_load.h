// Pieces shared by the load programs (tests/bench/stream_load_bench,
// tests/load/soak): a live 120 Hz StreamSegment session on the gRPC callback
// API (no thread per session), percentiles, and /proc readings of the server.
#ifndef DTFCN_TESTS_LOAD_LIVE_LOAD_H_
#define DTFCN_TESTS_LOAD_LIVE_LOAD_H_

#include <sys/types.h>

#include <chrono>
#include <cstdint>
#include <deque>
#include <mutex>
#include <string>
#include <vector>

#include "dtfcn/v1/segmenter.grpc.pb.h"
#include "grpcpp/grpcpp.h"
#include "model/io/motion.h"

namespace dtfcn::load {

using Clock = std::chrono::steady_clock;

struct LiveLoad {
  const Motion* take = nullptr;  // streamed in a loop
  std::string model;
  double rate = 120;             // frames per second
  int chunk_frames = 4;          // frames per message
  // > 1: a capture of this many performers in each stream (the take at a
  // different phase for each), every message holding all of them.
  int performers = 1;
  // Final labels arriving in [measure_from, measure_until) are timed.
  Clock::time_point measure_from, measure_until = Clock::time_point::max();
};

// One session: frames go out on the ideal `rate` schedule from `start`, in
// whole chunks, whenever Tick() finds them due; after `frames` frames (or a
// Tick with last = true) the session half-closes and waits for its labels.
class LiveSession final : public grpc::ClientBidiReactor<v1::StreamSegmentRequest, v1::StreamSegmentResponse> {
 public:
  LiveSession(v1::Segmenter::Stub* stub, const LiveLoad* load, Clock::time_point start, int64_t frames = -1);

  void Tick(Clock::time_point now, bool last);
  void Cancel() { context_.TryCancel(); }
  bool done() { return Read(done_); }
  grpc::Status status() { return Read(status_); }
  // Refused at its config (RESOURCE_EXHAUSTED before any label), and how
  // long after the call started the refusal came.
  bool refused() { return Read(refused_); }
  double refused_after_ms() { return Read(refused_after_ms_); }
  // How long after the call started its first reply came (a message, or the
  // call's end without one, e.g. a refusal); -1 if none yet.
  double first_reply_ms() { return Read(first_reply_ms_); }
  // The server's retry hint of a refusal (trailer dtfcn-retry-after-ms; 2 s if none).
  std::chrono::milliseconds retry_after() { return Read(retry_after_); }
  int64_t final_labels() { return Read(final_labels_); }
  // Messages sent (config and chunks) and received so far.
  int64_t messages_sent() { return Read(messages_sent_); }
  int64_t messages_received() { return Read(messages_received_); }
  // Beyond the lookahead: label arrival - capture time of the frame that made it final.
  const std::vector<double>& delays_ms() const { return delays_ms_; }
  // Label arrival - sending of the chunk with the frame that made it final.
  const std::vector<double>& send_delays_ms() const { return send_delays_ms_; }
  // Label arrival - capture time of the labelled frame itself (the whole
  // delay a client sees, lookahead included).
  const std::vector<double>& label_delays_ms() const { return label_delays_ms_; }

  void OnWriteDone(bool ok) override;
  void OnReadDone(bool ok) override;
  void OnDone(const grpc::Status& status) override;

 private:
  void MaybeWrite();  // under mu_
  void TimeLabels(const v1::LabelUpdate& update, Clock::time_point now);  // under mu_
  void NoteReply(Clock::time_point now);                                  // under mu_
  // A copy of a field the reactor's callbacks write, taken under mu_.
  template <class T>
  T Read(const T& field) {
    std::lock_guard lock(mu_);
    return field;
  }

  const LiveLoad* load_;
  const Clock::time_point start_;
  const int64_t frames_;
  grpc::ClientContext context_;
  v1::StreamSegmentResponse response_;
  int64_t lookahead_ = 0;
  std::vector<double> delays_ms_, send_delays_ms_, label_delays_ms_;
  std::vector<Clock::time_point> chunk_sent_at_;
  std::mutex mu_;
  std::deque<v1::StreamSegmentRequest> queue_;  // front() is being written
  bool writing_ = false, closed_ = false, writes_done_ = false, done_ = false;
  int64_t sent_ = 0, final_labels_ = 0, messages_sent_ = 0, messages_received_ = 0;
  grpc::Status status_;
  const Clock::time_point called_at_ = Clock::now();
  bool refused_ = false;
  double refused_after_ms_ = 0;
  double first_reply_ms_ = -1;
  std::chrono::milliseconds retry_after_{2000};
};

struct Percentiles {
  double p50 = 0, p99 = 0, max = 0;
};
Percentiles Summarize(std::vector<double> v);

// CPU seconds (user + system) the process has used so far; 0 if unknown.
double CpuSeconds(pid_t pid);

}  // namespace dtfcn::load

#endif  // DTFCN_TESTS_LOAD_LIVE_LOAD_H_

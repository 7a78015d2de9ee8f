// A recorded or captured take streamed to dtfcn-server as one live session
// that outlives the server going away: on UNAVAILABLE (a restart, a drain)
// it reconnects, backing off, and resumes on a new stream from a little
// before the first frame without a final label (StreamReady.history_frames,
// moved back onto the model's resampling grid so the new stream resamples
// as the first did). Every frame's final label is handed out exactly once,
// in order, so a program sees the labels of an uninterrupted stream.
#ifndef DTFCN_CLIENT_LIB_RESUMABLE_SESSION_H_
#define DTFCN_CLIENT_LIB_RESUMABLE_SESSION_H_

#include <chrono>
#include <cstdint>
#include <functional>
#include <span>
#include <string>

#include "absl/status/status.h"
#include "client/lib/client.h"

namespace dtfcn::client {

struct ResumableSessionOptions {
  double rate = 0;       // frames sent per second, as if captured live; 0 = as fast as possible
  int chunk_frames = 1;  // frames per message
  // Give up after this long of reconnecting without any new final label.
  double reconnect_seconds = 30;
};

// Called on the session's reader thread, one call at a time, with no lock held.
struct ResumableSessionCallbacks {
  // The first stream's StreamReady (model, version, lookahead).
  std::function<void(const v1::StreamReady&)> on_ready;
  // Frame `frame` of the take got its final label; `sent` is when it was first sent.
  std::function<void(int64_t frame, const std::string& label, float confidence,
                     std::chrono::steady_clock::time_point sent)>
      on_final;
  // A line for the user: "connection lost: ...", "resuming at frame ...".
  std::function<void(const std::string& note)> on_note;
};

// Streams `positions` ([frames, J, 3] in the config's joint order) to its
// end. OK once every frame has its final label; the stream's error if it is
// not UNAVAILABLE; UNAVAILABLE after `reconnect_seconds` without progress.
absl::Status StreamResumably(const SegmenterClient& client, v1::StreamConfig config, std::span<const float> positions,
                             int64_t frames, const ResumableSessionOptions& options,
                             const ResumableSessionCallbacks& callbacks);

// The latest frame at or before `frame` on the model's resampling grid of
// the whole take (its index times model_rate / stream_rate is whole); 0 if none.
int64_t AlignedResumeFrame(int64_t frame, double stream_rate, double model_rate);

}  // namespace dtfcn::client

#endif  // DTFCN_CLIENT_LIB_RESUMABLE_SESSION_H_

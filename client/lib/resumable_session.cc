#include "client/lib/resumable_session.h"

#include <algorithm>
#include <cmath>
#include <mutex>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace dtfcn::client {
namespace {

using Clock = std::chrono::steady_clock;

// What the reader thread and the sending loop share.
class Progress {
 public:
  Progress(int64_t frames, const ResumableSessionCallbacks& callbacks)
      : sent_at_(static_cast<size_t>(frames)), callbacks_(callbacks) {}

  void MarkSent(int64_t from, int64_t to) {
    std::lock_guard lock(mu_);
    const Clock::time_point now = Clock::now();
    for (int64_t i = from; i < to; ++i) sent_at_[static_cast<size_t>(i)] = now;
  }

  // A response of the stream that started at frame `base` of the take. The
  // callbacks run after the lock is released (only the current stream's
  // reader thread gets here, so they still run one at a time, in order).
  void OnResponse(int64_t base, const v1::StreamSegmentResponse& r) {
    bool first_ready = false;
    int64_t first_new = 0, new_frames = 0;  // the label indices of this response not labelled before
    std::vector<Clock::time_point> sent;
    {
      std::lock_guard lock(mu_);
      if (r.has_ready() && !have_ready_) {
        ready_ = r.ready();
        have_ready_ = first_ready = true;
      } else if (r.has_labels() && r.labels().final()) {
        const int64_t first = base + r.labels().first_frame();
        first_new = std::max<int64_t>(final_frames_ - first, 0);  // resent history: labelled by an earlier stream
        new_frames = std::max<int64_t>(r.labels().labels_size() - first_new, 0);
        for (int64_t i = 0; i < new_frames; ++i) sent.push_back(sent_at_[static_cast<size_t>(first + first_new + i)]);
        final_frames_ += new_frames;
      }
    }
    if (first_ready && callbacks_.on_ready) callbacks_.on_ready(r.ready());
    if (!callbacks_.on_final) return;
    const int64_t first = base + r.labels().first_frame();
    for (int64_t i = 0; i < new_frames; ++i) {
      const int k = static_cast<int>(first_new + i);
      callbacks_.on_final(first + k, r.labels().labels(k), r.labels().confidences(k), sent[static_cast<size_t>(i)]);
    }
  }

  int64_t final_frames() {
    std::lock_guard lock(mu_);
    return final_frames_;
  }

  // Where a new stream starts, and the version it pins (0 before the first StreamReady).
  int64_t ResumeFrame(double stream_rate, int64_t* version) {
    std::lock_guard lock(mu_);
    if (!have_ready_) return 0;
    *version = ready_.version();
    return AlignedResumeFrame(final_frames_ - ready_.history_frames(), stream_rate, ready_.model_frame_rate());
  }

 private:
  std::mutex mu_;
  std::vector<Clock::time_point> sent_at_;
  v1::StreamReady ready_;
  bool have_ready_ = false;
  int64_t final_frames_ = 0;  // frames of the take with their final label
  const ResumableSessionCallbacks& callbacks_;
};

}  // namespace

int64_t AlignedResumeFrame(int64_t frame, double stream_rate, double model_rate) {
  if (model_rate <= 0 || stream_rate <= 0) return 0;
  for (int64_t s = std::max<int64_t>(frame, 0); s > 0 && frame - s < 100000; --s) {
    const double k = static_cast<double>(s) * model_rate / stream_rate;
    if (std::abs(k - std::round(k)) < 1e-6) return s;
  }
  return 0;
}

absl::Status StreamResumably(const SegmenterClient& client, v1::StreamConfig config, std::span<const float> positions,
                             int64_t frames, const ResumableSessionOptions& options,
                             const ResumableSessionCallbacks& callbacks) {
  if (options.chunk_frames < 1) return absl::InvalidArgumentError("chunk_frames must be at least 1");
  const int64_t per_frame = frames > 0 ? static_cast<int64_t>(positions.size()) / frames : 0;
  Progress progress(frames, callbacks);
  auto note = [&](const std::string& line) {
    if (callbacks.on_note) callbacks.on_note(line);
  };
  const Clock::time_point start = Clock::now();
  int64_t sent = 0;  // frames of the take sent so far, over all streams
  int reconnects = 0;
  Clock::time_point lost_since;
  while (true) {
    int64_t base = 0;
    if (reconnects > 0) {
      int64_t version = 0;
      base = progress.ResumeFrame(config.frame_rate(), &version);
      if (version > 0) config.set_version(version);  // the same model to the end
      note(absl::StrFormat("resuming at frame %d (%d frames have final labels)", base, progress.final_frames()));
    }
    const int64_t final_before = progress.final_frames();
    absl::Status status;
    auto session = LiveSession::Open(client, config,
                                     [&, base](const v1::StreamSegmentResponse& r) { progress.OnResponse(base, r); });
    if (session.ok()) {
      for (int64_t f = base; f < frames; f += options.chunk_frames) {
        const int64_t n = std::min<int64_t>(options.chunk_frames, frames - f);
        if (f + n > sent) {
          if (options.rate > 0) {  // the chunk goes out when its last frame has been "captured"
            std::this_thread::sleep_until(start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(
                                                      static_cast<double>(f + n - 1) / options.rate)));
          }
          progress.MarkSent(std::max(f, sent), f + n);
        }
        if (!(*session)->Push(positions.data() + f * per_frame, n)) break;
        sent = std::max(sent, f + n);
      }
      status = (*session)->Finish();
    } else {
      status = session.status();
    }
    if (status.ok()) return absl::OkStatus();
    if (!absl::IsUnavailable(status)) return status;
    if (progress.final_frames() > final_before) reconnects = 0;  // that stream got somewhere
    if (reconnects == 0) lost_since = Clock::now();
    const double lost_seconds = std::chrono::duration<double>(Clock::now() - lost_since).count();
    if (lost_seconds > options.reconnect_seconds) {
      return absl::UnavailableError(absl::StrFormat("%s (gave up after %.0f s of reconnecting, --reconnect_seconds)",
                                                    status.message(), lost_seconds));
    }
    if (reconnects == 0) note(absl::StrCat("connection lost: ", status.message()));
    std::this_thread::sleep_for(std::chrono::milliseconds(std::min(200 << std::min(reconnects, 3), 1000)));
    ++reconnects;
  }
}

}  // namespace dtfcn::client

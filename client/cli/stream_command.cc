#include "client/cli/stream_command.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "model/io/kinematics.h"
#include "model/util/status_macros.h"

namespace dtfcn::cli {
namespace {

using Clock = std::chrono::steady_clock;

// Prints segments (runs of one final label) as they close, with the mean
// confidence of their frames: the same segments Segment gives.
class SegmentPrinter {
 public:
  SegmentPrinter(std::ostream& out, double frame_rate) : out_(out), rate_(frame_rate) {}
  void Add(const std::string& label, float confidence) {
    if (frames_ > 0 && label != label_) Close();
    if (frames_ == 0) {
      label_ = label;
      start_ = next_;
      sum_ = 0;
    }
    sum_ += confidence;
    ++frames_;
    ++next_;
  }
  void Close() {
    if (frames_ == 0) return;
    out_ << absl::StreamFormat("  %8d %8d %9.2f %9.2f  %-18s %.2f\n", start_, next_, start_ / rate_, next_ / rate_,
                               label_, sum_ / static_cast<double>(frames_));
    frames_ = 0;
  }

 private:
  std::ostream& out_;
  double rate_;
  std::string label_;
  int64_t start_ = 0, next_ = 0, frames_ = 0;
  double sum_ = 0;
};

// The latest frame at or before `frame` that lies on the model's resampling
// grid of the whole take (its index times model_rate / stream_rate is whole),
// so that a stream resumed there resamples exactly as the first one did.
int64_t AlignedResumeFrame(int64_t frame, double stream_rate, double model_rate) {
  if (model_rate <= 0 || stream_rate <= 0) return 0;
  for (int64_t s = std::max<int64_t>(frame, 0); s > 0 && frame - s < 100000; --s) {
    const double k = static_cast<double>(s) * model_rate / stream_rate;
    if (std::abs(k - std::round(k)) < 1e-6) return s;
  }
  return 0;
}

int64_t FinalFrames(std::mutex& mu, const int64_t& final_frames) {
  std::lock_guard lock(mu);
  return final_frames;
}

}  // namespace

absl::Status RunStream(const std::string& file, const StreamCommandOptions& options, std::ostream& out) {
  if (options.chunk_frames < 1) return absl::InvalidArgumentError("--chunk_frames must be at least 1");
  ASSIGN_OR_RETURN(const Motion motion, ReadMotionFromBvhFile(file));
  const double rate = options.rate < 0 ? motion.frame_rate : options.rate;
  ASSIGN_OR_RETURN(client::SegmenterClient segmenter, client::SegmenterClient::Create(options.server));
  v1::StreamConfig config;
  config.set_model(options.model);
  config.set_version(options.version);
  config.set_frame_rate(motion.frame_rate);
  for (const std::string& j : motion.joint_names) config.add_joint_names(j);

  std::mutex mu;  // guards everything below that the reader thread touches
  std::vector<Clock::time_point> sent_at(static_cast<size_t>(motion.num_frames));
  std::vector<double> delays;
  v1::StreamReady ready;       // of the first stream
  bool have_ready = false;
  int64_t final_frames = 0;    // frames of the take with their final label
  SegmentPrinter segments(out, motion.frame_rate);
  // Responses of a stream that started at frame `base` of the take.
  auto on_response = [&](int64_t base, const v1::StreamSegmentResponse& r) {
    const Clock::time_point now = Clock::now();
    std::lock_guard lock(mu);
    if (r.has_ready() && !have_ready) {
      ready = r.ready();
      have_ready = true;
      out << absl::StreamFormat("%s: model %s version %d, labels final %d frames (%.2f s) after they arrive\n", file,
                                ready.model(), ready.version(), ready.lookahead_frames(),
                                ready.lookahead_frames() / motion.frame_rate);
      out << absl::StreamFormat("  %8s %8s %9s %9s  %-18s %s\n", "start", "end", "start_s", "end_s", "label",
                                "confidence");
    } else if (r.has_labels() && r.labels().final()) {
      for (int i = 0; i < r.labels().labels_size(); ++i) {
        const int64_t f = base + r.labels().first_frame() + i;
        if (f < final_frames) continue;  // resent history: labelled by the stream before
        segments.Add(r.labels().labels(i), r.labels().confidences(i));
        delays.push_back(std::chrono::duration<double, std::milli>(now - sent_at[static_cast<size_t>(f)]).count());
        ++final_frames;
      }
    }
    out.flush();
  };

  const int per_frame = motion.num_joints() * 3;
  const Clock::time_point start = Clock::now();
  int64_t sent = 0;  // frames of the take sent so far, over all streams
  int reconnects = 0;
  Clock::time_point lost_since;
  while (true) {
    int64_t base = 0;
    if (reconnects > 0) {
      std::lock_guard lock(mu);
      if (have_ready) {
        config.set_version(ready.version());  // the same model to the end
        base = AlignedResumeFrame(final_frames - ready.history_frames(), motion.frame_rate, ready.model_frame_rate());
      }
      out << absl::StreamFormat("stream: resuming at frame %d (%d frames have final labels)\n", base, final_frames);
    }
    absl::Status status;
    const int64_t final_before = FinalFrames(mu, final_frames);
    auto session = client::LiveSession::Open(
        segmenter, config, [&, base](const v1::StreamSegmentResponse& r) { on_response(base, r); });
    if (session.ok()) {
      for (int64_t f = base; f < motion.num_frames; f += options.chunk_frames) {
        const int64_t n = std::min<int64_t>(options.chunk_frames, motion.num_frames - f);
        if (f + n > sent) {
          if (rate > 0) {  // the chunk goes out when its last frame has been "captured"
            std::this_thread::sleep_until(start + std::chrono::duration_cast<Clock::duration>(
                                                      std::chrono::duration<double>(static_cast<double>(f + n - 1) / rate)));
          }
          std::lock_guard lock(mu);
          const Clock::time_point now = Clock::now();
          for (int64_t i = std::max(f, sent); i < f + n; ++i) sent_at[static_cast<size_t>(i)] = now;
        }
        if (!(*session)->Push(motion.positions.data() + f * per_frame, n)) break;
        sent = std::max(sent, f + n);
      }
      status = (*session)->Finish();
    } else {
      status = session.status();
    }
    if (status.ok()) break;
    if (!absl::IsUnavailable(status)) return status;
    if (FinalFrames(mu, final_frames) > final_before) reconnects = 0;  // that stream got somewhere
    if (reconnects == 0) lost_since = Clock::now();
    const double lost_seconds = std::chrono::duration<double>(Clock::now() - lost_since).count();
    if (lost_seconds > options.reconnect_seconds) {
      return absl::UnavailableError(absl::StrFormat("%s (gave up after %.0f s of reconnecting, --reconnect_seconds)",
                                                    status.message(), lost_seconds));
    }
    if (reconnects == 0) out << "stream: connection lost: " << status.message() << "\n";
    std::this_thread::sleep_for(std::chrono::milliseconds(std::min(200 << std::min(reconnects, 3), 1000)));
    ++reconnects;
  }
  std::lock_guard lock(mu);
  segments.Close();
  std::sort(delays.begin(), delays.end());
  const auto at = [&](double q) { return delays.empty() ? 0.0 : delays[std::min(delays.size() - 1, static_cast<size_t>(q * delays.size()))]; };
  const double lookahead_ms = rate > 0 ? 1000.0 * static_cast<double>(ready.lookahead_frames()) / rate : 0;
  out << absl::StreamFormat("%d frames sent at %s, %d final labels\n", motion.num_frames,
                            rate > 0 ? absl::StrFormat("%.1f frames/s", rate) : std::string("full speed"), final_frames);
  out << absl::StreamFormat("delay from a frame's sending to its final label: p50 %.1f ms, p99 %.1f ms", at(0.5), at(0.99));
  if (rate > 0) {
    out << absl::StreamFormat(" (the lookahead alone is %.1f ms; the tail is flushed at the end)", lookahead_ms);
  }
  out << "\n";
  return absl::OkStatus();
}

}  // namespace dtfcn::cli

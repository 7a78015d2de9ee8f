#include "client/cli/stream_command.h"

#include <algorithm>
#include <chrono>
#include <mutex>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "model/io/kinematics.h"
#include "model/util/status_macros.h"

namespace dtfcn::cli {

absl::Status RunStream(const std::string& file, const StreamCommandOptions& options, std::ostream& out) {
  using Clock = std::chrono::steady_clock;
  if (options.chunk_frames < 1) return absl::InvalidArgumentError("--chunk_frames must be at least 1");
  ASSIGN_OR_RETURN(const Motion motion, ReadMotionFromBvhFile(file));
  const double rate = options.rate < 0 ? motion.frame_rate : options.rate;
  ASSIGN_OR_RETURN(client::SegmenterClient segmenter, client::SegmenterClient::Create(options.server));
  v1::StreamConfig config;
  config.set_model(options.model);
  config.set_version(options.version);
  config.set_frame_rate(motion.frame_rate);
  for (const std::string& j : motion.joint_names) config.add_joint_names(j);

  std::mutex mu;  // guards out, sent_at, delays, lookahead
  std::vector<Clock::time_point> sent_at(static_cast<size_t>(motion.num_frames));
  std::vector<double> delays;
  int64_t lookahead = 0, final_frames = 0;
  ASSIGN_OR_RETURN(auto session, client::LiveSession::Open(segmenter, config, [&](const v1::StreamSegmentResponse& r) {
    const Clock::time_point now = Clock::now();
    std::lock_guard lock(mu);
    if (r.has_ready()) {
      lookahead = r.ready().lookahead_frames();
      out << absl::StreamFormat("%s: model %s version %d, labels final %d frames (%.2f s) after they arrive\n", file,
                                r.ready().model(), r.ready().version(), lookahead, lookahead / motion.frame_rate);
      out << absl::StreamFormat("  %8s %8s %9s %9s  %-18s %s\n", "start", "end", "start_s", "end_s", "label",
                                "confidence");
    } else if (r.has_labels() && r.labels().final()) {
      for (int i = 0; i < r.labels().labels_size(); ++i) {
        const size_t f = static_cast<size_t>(r.labels().first_frame() + i);
        if (f < sent_at.size()) delays.push_back(std::chrono::duration<double, std::milli>(now - sent_at[f]).count());
      }
      final_frames += r.labels().labels_size();
    } else if (r.has_event() && r.event().kind() == v1::SegmentEvent::CLOSE) {
      const v1::Segment& s = r.event().segment();
      out << absl::StreamFormat("  %8d %8d %9.2f %9.2f  %-18s %.2f\n", s.start_frame(), s.end_frame(),
                                s.start_frame() / motion.frame_rate, s.end_frame() / motion.frame_rate, s.label(),
                                s.confidence());
    }
    out.flush();
  }));
  const int per_frame = motion.num_joints() * 3;
  const Clock::time_point start = Clock::now();
  for (int64_t f = 0; f < motion.num_frames; f += options.chunk_frames) {
    const int64_t n = std::min<int64_t>(options.chunk_frames, motion.num_frames - f);
    if (rate > 0) {  // the chunk goes out when its last frame has been "captured"
      std::this_thread::sleep_until(start + std::chrono::duration_cast<Clock::duration>(
                                                std::chrono::duration<double>(static_cast<double>(f + n - 1) / rate)));
    }
    {
      std::lock_guard lock(mu);
      const Clock::time_point now = Clock::now();
      for (int64_t i = f; i < f + n; ++i) sent_at[static_cast<size_t>(i)] = now;
    }
    if (!session->Push(motion.positions.data() + f * per_frame, n)) break;
  }
  RETURN_IF_ERROR(session->Finish());
  std::lock_guard lock(mu);
  std::sort(delays.begin(), delays.end());
  const auto at = [&](double q) { return delays.empty() ? 0.0 : delays[std::min(delays.size() - 1, static_cast<size_t>(q * delays.size()))]; };
  const double lookahead_ms = rate > 0 ? 1000.0 * static_cast<double>(lookahead) / rate : 0;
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

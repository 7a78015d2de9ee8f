#include "client/cli/stream_command.h"

#include <algorithm>
#include <chrono>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "client/cli/exit_code.h"
#include "client/lib/resumable_session.h"
#include "model/io/labels.h"
#include "model/io/motion_file.h"
#include "model/util/status_macros.h"

namespace dtfcn::cli {
namespace {

// Prints segments (runs of one final label) as they close, with the mean
// confidence of their frames: the same segments Segment gives.
class SegmentPrinter {
 public:
  SegmentPrinter(std::ostream& out, double frame_rate) : out_(out), rate_(frame_rate) {}
  void Add(int64_t frame, const std::string& label, float confidence) {
    if (std::optional<ScoredSegment> closed = tracker_.Add(frame, Index(label), confidence)) Print(*closed);
  }
  void Close(int64_t end) {
    if (std::optional<ScoredSegment> last = tracker_.Close(end)) Print(*last);
  }

 private:
  int Index(const std::string& label) {
    auto it = std::find(names_.begin(), names_.end(), label);
    if (it != names_.end()) return static_cast<int>(it - names_.begin());
    names_.push_back(label);
    return static_cast<int>(names_.size()) - 1;
  }
  void Print(const ScoredSegment& s) {
    out_ << absl::StreamFormat("  %8d %8d %9.2f %9.2f  %-18s %.2f\n", s.span.start, s.span.end, s.span.start / rate_,
                               s.span.end / rate_, names_[s.span.label], s.confidence);
  }

  std::ostream& out_;
  double rate_;
  std::vector<std::string> names_;
  SegmentTracker tracker_;
};

}  // namespace

absl::Status RunStream(const std::string& file, const StreamCommandOptions& options, std::ostream& out) {
  if (options.chunk_frames < 1) return UsageError("--chunk_frames must be at least 1");
  ASSIGN_OR_RETURN(const Motion motion, ReadMotionFile(file));
  const double rate = options.rate < 0 ? motion.frame_rate : options.rate;
  ASSIGN_OR_RETURN(client::SegmenterClient segmenter, client::SegmenterClient::Create(options.server));
  v1::StreamConfig config;
  config.set_model(options.model);
  config.set_version(options.version);
  config.set_frame_rate(motion.frame_rate);
  config.set_skeleton_map(options.skeleton_map);
  config.set_disable_unknown(options.no_unknown);
  for (const std::string& j : motion.joint_names) config.add_joint_names(j);

  // Touched by the session's reader thread only, one callback at a time; read here after it ends.
  v1::StreamReady ready;
  std::vector<double> delays;
  int64_t final_frames = 0;
  SegmentPrinter segments(out, motion.frame_rate);
  client::ResumableSessionCallbacks callbacks;
  callbacks.on_ready = [&](const v1::StreamReady& r) {
    ready = r;
    std::string map = r.skeleton_map().empty() ? "" : absl::StrCat(", skeleton map ", r.skeleton_map());
    if (!r.absent_points().empty()) absl::StrAppend(&map, " (absent: ", absl::StrJoin(r.absent_points(), ", "), ")");
    out << absl::StreamFormat("%s: model %s version %d%s, labels final %d frames (%.2f s) after they arrive\n", file,
                              r.model(), r.version(), map, r.lookahead_frames(), r.lookahead_frames() / motion.frame_rate);
    out << absl::StreamFormat("  %8s %8s %9s %9s  %-18s %s\n", "start", "end", "start_s", "end_s", "label",
                              "confidence");
    out.flush();
  };
  callbacks.on_final = [&](int64_t frame, const std::string& label, float confidence,
                           std::chrono::steady_clock::time_point sent) {
    segments.Add(frame, label, confidence);
    delays.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - sent).count());
    final_frames = frame + 1;
    out.flush();
  };
  callbacks.on_note = [&](const std::string& note) { out << "stream: " << note << std::endl; };
  RETURN_IF_ERROR(client::StreamResumably(segmenter, config, motion.positions, motion.num_frames,
                                          {.rate = rate,
                                           .chunk_frames = options.chunk_frames,
                                           .reconnect_seconds = options.reconnect_seconds},
                                          callbacks));
  segments.Close(final_frames);
  std::sort(delays.begin(), delays.end());
  const auto at = [&](double q) {
    return delays.empty() ? 0.0 : delays[std::min(delays.size() - 1, static_cast<size_t>(q * delays.size()))];
  };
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

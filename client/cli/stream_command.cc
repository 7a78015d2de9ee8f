#include "client/cli/stream_command.h"

#include <algorithm>
#include <chrono>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "client/cli/capture_take.h"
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

using Clock = std::chrono::steady_clock;

// p50 and p99 of the delays, and the line that reports them.
std::string DelayLine(std::vector<double> delays, double rate, double lookahead_ms) {
  std::sort(delays.begin(), delays.end());
  const auto at = [&](double q) {
    return delays.empty() ? 0.0 : delays[std::min(delays.size() - 1, static_cast<size_t>(q * delays.size()))];
  };
  std::string line = absl::StrFormat("delay from a frame's sending to its final label: p50 %.1f ms, p99 %.1f ms",
                                     at(0.5), at(0.99));
  if (rate > 0) {
    absl::StrAppendFormat(&line, " (the lookahead alone is %.1f ms; the tail is flushed at the end)", lookahead_ms);
  }
  return line + "\n";
}

std::string SentAt(double rate) {
  return rate > 0 ? absl::StrFormat("%.1f frames/s", rate) : std::string("full speed");
}

// What every stream of the command asks for, at the take's rate.
v1::StreamConfig BaseConfig(const StreamCommandOptions& options, double frame_rate) {
  v1::StreamConfig config;
  config.set_model(options.model);
  config.set_version(options.version);
  config.set_frame_rate(frame_rate);
  config.set_disable_unknown(options.no_unknown);
  return config;
}

// The performers of a capture in one stream, one message per --chunk_frames
// frames holding every performer present in them.
absl::Status StreamCapture(const CaptureTake& take, const StreamCommandOptions& options, std::ostream& out) {
  const double rate = options.rate < 0 ? take.frame_rate : options.rate;
  ASSIGN_OR_RETURN(client::SegmenterClient segmenter, client::SegmenterClient::Create(options.server));
  v1::StreamConfig config = BaseConfig(options, take.frame_rate);
  AddPerformers(take, &config);
  for (v1::StreamPerformer& p : *config.mutable_performers()) p.set_skeleton_map(options.skeleton_map);

  // Sending times by frame, written before the frame is sent; the reader thread
  // reads an entry only after the server labelled that frame.
  std::vector<Clock::time_point> sent(static_cast<size_t>(take.num_frames));
  // The reader thread's alone until the session ends.
  std::vector<double> delays;
  std::vector<int64_t> final_labels(take.performers.size(), 0);
  double lookahead_ms = 0;
  auto on_response = [&](const v1::StreamSegmentResponse& r) {
    if (r.has_ready()) {
      out << absl::StreamFormat("capture of %d performers at %g frames/s, %d frames\n", r.ready().performers_size(),
                                take.frame_rate, take.num_frames);
      for (const v1::StreamReady& p : r.ready().performers()) {
        std::string map = p.skeleton_map().empty() ? "" : absl::StrCat(", skeleton map ", p.skeleton_map());
        if (!p.absent_points().empty()) absl::StrAppend(&map, " (absent: ", absl::StrJoin(p.absent_points(), ", "), ")");
        out << absl::StreamFormat("  %s: model %s version %d%s, labels final %d frames after they arrive\n",
                                  p.performer(), p.model(), p.version(), map, p.lookahead_frames());
        if (rate > 0) lookahead_ms = std::max(lookahead_ms, 1000.0 * static_cast<double>(p.lookahead_frames()) / rate);
      }
      out << absl::StreamFormat("  %-16s %8s %8s %9s %9s  %-18s %s\n", "performer", "start", "end", "start_s", "end_s",
                                "label", "confidence");
    }
    for (const v1::LabelUpdate& u : r.label_updates().updates()) {
      if (!u.final()) continue;
      final_labels[static_cast<size_t>(u.performer())] += u.labels_size();
      const Clock::time_point now = Clock::now();
      for (int i = 0; i < u.labels_size(); ++i) {
        delays.push_back(std::chrono::duration<double, std::milli>(now - sent[static_cast<size_t>(u.first_frame() + i)]).count());
      }
    }
    if (r.has_event() && r.event().kind() == v1::SegmentEvent::CLOSE) {
      const v1::Segment& s = r.event().segment();
      out << absl::StreamFormat("  %-16s %8d %8d %9.2f %9.2f  %-18s %.2f\n",
                                take.performers[static_cast<size_t>(r.event().performer())].name, s.start_frame(),
                                s.end_frame(), s.start_frame() / take.frame_rate, s.end_frame() / take.frame_rate,
                                s.label(), s.confidence());
    }
    out.flush();
  };
  ASSIGN_OR_RETURN(std::unique_ptr<client::LiveSession> session,
                   client::LiveSession::Open(segmenter, config, on_response));
  const Clock::time_point start = Clock::now();
  for (int64_t f = 0; f < take.num_frames; f += options.chunk_frames) {
    const int64_t n = std::min<int64_t>(options.chunk_frames, take.num_frames - f);
    if (rate > 0) {  // the chunk goes out when its last frame has been "captured"
      std::this_thread::sleep_until(start + std::chrono::duration_cast<Clock::duration>(
                                                std::chrono::duration<double>(static_cast<double>(f + n - 1) / rate)));
    }
    v1::FrameChunk chunk;
    AppendCaptureFrames(take, f, n, &chunk);
    const Clock::time_point now = Clock::now();
    for (int64_t i = f; i < f + n; ++i) sent[static_cast<size_t>(i)] = now;
    if (!session->PushChunk(std::move(chunk), n)) break;  // the stream ended: Finish() says why
  }
  RETURN_IF_ERROR(session->Finish());
  out << absl::StreamFormat("%d frames sent at %s; final labels:", take.num_frames, SentAt(rate));
  for (size_t p = 0; p < take.performers.size(); ++p) {
    out << absl::StreamFormat(" %s %d", take.performers[p].name, final_labels[p]);
  }
  out << "\n" << DelayLine(std::move(delays), rate, lookahead_ms);
  return absl::OkStatus();
}

absl::Status StreamOneTake(const std::string& file, const Motion& motion, const StreamCommandOptions& options,
                           std::ostream& out) {
  const double rate = options.rate < 0 ? motion.frame_rate : options.rate;
  ASSIGN_OR_RETURN(client::SegmenterClient segmenter, client::SegmenterClient::Create(options.server));
  v1::StreamConfig config = BaseConfig(options, motion.frame_rate);
  config.set_skeleton_map(options.skeleton_map);
  for (const std::string& j : motion.joint_names) config.add_joint_names(j);
  for (int parent : motion.parents) config.add_joint_parents(parent);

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
  const double lookahead_ms = rate > 0 ? 1000.0 * static_cast<double>(ready.lookahead_frames()) / rate : 0;
  out << absl::StreamFormat("%d frames sent at %s, %d final labels\n", motion.num_frames, SentAt(rate), final_frames);
  out << DelayLine(std::move(delays), rate, lookahead_ms);
  return absl::OkStatus();
}

}  // namespace

absl::Status RunStream(const std::vector<std::string>& files, const StreamCommandOptions& options, std::ostream& out) {
  if (files.empty()) return UsageError("usage: dtfcn stream FILE... (one take, or several performers side by side)");
  if (options.chunk_frames < 1) return UsageError("--chunk_frames must be at least 1");
  ASSIGN_OR_RETURN(CaptureTake take, ReadCapture(files, {.asf_path = options.asf}));
  if (take.performers.size() > 1) return StreamCapture(take, options, out);
  return StreamOneTake(files[0], take.performers[0].motion, options, out);
}

}  // namespace dtfcn::cli

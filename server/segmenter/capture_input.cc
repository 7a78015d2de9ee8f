#include "server/segmenter/capture_input.h"

#include <algorithm>
#include <cmath>
#include <span>
#include <utility>

#include "absl/strings/str_cat.h"
#include "model/io/coordinates.h"
#include "model/io/motion.h"

namespace dtfcn::server {

absl::StatusOr<std::vector<PerformerRig>> PerformerRigs(const v1::StreamConfig& config, int max_performers) {
  std::vector<PerformerRig> rigs;
  if (config.performers().empty()) {
    rigs.push_back({.rig = config, .field = "config", .model = config.model(), .version = config.version()});
    rigs.back().rig.clear_performers();
    return rigs;
  }
  if (!config.joint_names().empty() || !config.skeleton_map().empty() || !config.joint_parents().empty()) {
    return absl::InvalidArgumentError(
        "config.joint_names, joint_parents and skeleton_map must be empty when config.performers lists the "
        "performers (each performer has its own)");
  }
  if (config.performers_size() > max_performers) {
    return absl::ResourceExhaustedError(absl::StrCat("config.performers lists ", config.performers_size(),
                                                     " performers; a stream takes at most ", max_performers));
  }
  for (int p = 0; p < config.performers_size(); ++p) {
    const v1::StreamPerformer& performer = config.performers(p);
    const std::string field = absl::StrCat("config.performers[", p, "]");
    if (performer.name().empty()) return absl::InvalidArgumentError(absl::StrCat(field, ".name is empty"));
    for (const PerformerRig& earlier : rigs) {
      if (earlier.name == performer.name()) {
        return absl::InvalidArgumentError(
            absl::StrCat(field, ".name '", performer.name(), "' is already an earlier performer's"));
      }
    }
    PerformerRig& rig = rigs.emplace_back();
    rig.rig.set_frame_rate(config.frame_rate());
    rig.rig.mutable_joint_names()->CopyFrom(performer.joint_names());
    rig.rig.mutable_joint_parents()->CopyFrom(performer.joint_parents());
    rig.rig.set_skeleton_map(performer.skeleton_map());
    rig.name = performer.name();
    rig.field = absl::StrCat(field, " (", performer.name(), ")");
    const bool own_model = !performer.model().empty();
    rig.model = own_model ? performer.model() : config.model();
    rig.version = own_model ? performer.version() : config.version();
  }
  return rigs;
}

void FrameMap::Add(int64_t stream_frame) {
  if (!runs_.empty() && runs_.back().stream_first + runs_.back().count == stream_frame) {
    ++runs_.back().count;
  } else {
    runs_.push_back({.first = frames_, .stream_first = stream_frame, .count = 1});
  }
  ++frames_;
}

const FrameMap::Run& FrameMap::RunOf(int64_t frame) const {
  // The last run starting at or before `frame` (runs are few: one per absence).
  auto it = std::upper_bound(runs_.begin(), runs_.end(), frame,
                             [](int64_t f, const Run& r) { return f < r.first; });
  return *std::prev(it);
}

int64_t FrameMap::ToStream(int64_t frame) const {
  const Run& r = RunOf(frame);
  return r.stream_first + (frame - r.first);
}

void FrameMap::ForEachRun(int64_t first, int64_t n, absl::FunctionRef<void(int64_t, int64_t, int64_t)> run) const {
  int64_t done = 0;
  while (done < n) {
    const Run& r = RunOf(first + done);
    const int64_t at = first + done - r.first;
    const int64_t count = std::min(n - done, r.count - at);
    run(done, r.stream_first + at, count);
    done += count;
  }
}

void FrameMap::DropBefore(int64_t frame) {
  while (runs_.size() > 1 && runs_[1].first <= frame) runs_.pop_front();
}

CaptureInput::CaptureInput(std::vector<StreamInput> performers, std::vector<std::string> names,
                           int64_t max_chunk_frames)
    : performers_(std::move(performers)), names_(std::move(names)), max_chunk_frames_(max_chunk_frames) {}

std::string CaptureInput::Whose(int p) const {
  if (performers_.size() == 1) return "";
  return absl::StrCat(" of performer ", p, " (", names_[static_cast<size_t>(p)], ")");
}

absl::Status CaptureInput::Accept(const v1::FrameChunk& chunk, std::vector<PerformerBuffer>* buffers) {
  if (chunk.first_frame() != frames_in_) {
    return absl::InvalidArgumentError(absl::StrCat("chunk starts at frame ", chunk.first_frame(), ", expected frame ",
                                                   frames_in_, " (frames must arrive in order, once)"));
  }
  const int64_t performers = num_performers();
  // Values of one frame in which everyone is present.
  int64_t all_present = 0;
  for (const StreamInput& p : performers_) all_present += int64_t{p.input_joints()} * 3;
  const int64_t values = chunk.positions_size();
  int64_t n = 0;
  if (chunk.absent().empty()) {
    if (all_present == 0 || values % all_present != 0) {
      return absl::InvalidArgumentError(absl::StrCat("chunk has ", values, " values, not a multiple of ",
                                                     all_present / 3, " joints x 3"));
    }
    n = values / all_present;
  } else {
    if (chunk.absent_size() % performers != 0) {
      return absl::InvalidArgumentError(absl::StrCat("chunk.absent has ", chunk.absent_size(),
                                                     " marks, not a multiple of the stream's ", performers,
                                                     " performer(s)"));
    }
    n = chunk.absent_size() / performers;
    int64_t expected = 0;
    for (int64_t i = 0; i < chunk.absent_size(); ++i) {
      if (!chunk.absent(static_cast<int>(i))) expected += int64_t{performers_[static_cast<size_t>(i % performers)].input_joints()} * 3;
    }
    if (values != expected) {
      return absl::InvalidArgumentError(absl::StrCat("chunk has ", values, " values, but its ", n,
                                                     " frame(s) hold ", expected / 3,
                                                     " joints of present performers x 3 (chunk.absent)"));
    }
  }
  if (n > max_chunk_frames_) {
    return absl::ResourceExhaustedError(absl::StrCat("chunk of ", n, " frames is over the limit of ", max_chunk_frames_));
  }
  const std::span<const float> positions(chunk.positions().data(), static_cast<size_t>(values));
  const auto present = [&](int64_t f, int64_t p) {
    return chunk.absent().empty() || !chunk.absent(static_cast<int>(f * performers + p));
  };
  if (const size_t first_bad = FirstBadCoordinate(positions); first_bad < positions.size()) {
    // Walk the layout to the bad value's frame, performer and joint.
    int64_t at = 0;
    for (int64_t f = 0; f < n; ++f) {
      for (int64_t p = 0; p < performers; ++p) {
        if (!present(f, p)) continue;
        const int64_t size = int64_t{performers_[static_cast<size_t>(p)].input_joints()} * 3;
        if (static_cast<int64_t>(first_bad) < at + size) {
          const float v = positions[first_bad];
          const std::string where = absl::StrCat(" in frame ", frames_in_ + f, ", joint ",
                                                 (static_cast<int64_t>(first_bad) - at) / 3, Whose(static_cast<int>(p)));
          if (!std::isfinite(v)) return absl::InvalidArgumentError(absl::StrCat("non-finite position", where));
          return absl::InvalidArgumentError(absl::StrCat("position ", v, where, " is beyond ±", kMaxCoordinate));
        }
        at += size;
      }
    }
  }
  const float* in = positions.data();
  for (int64_t f = 0; f < n; ++f) {
    for (int64_t p = 0; p < performers; ++p) {
      if (!present(f, p)) continue;
      StreamInput& input = performers_[static_cast<size_t>(p)];
      PerformerBuffer& buffer = (*buffers)[static_cast<size_t>(p)];
      input.AppendChecked(in, &buffer.pending);
      buffer.frames.Add(frames_in_ + f);
      in += int64_t{input.input_joints()} * 3;
    }
  }
  frames_in_ += n;
  return absl::OkStatus();
}

}  // namespace dtfcn::server

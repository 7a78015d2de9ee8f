// The frames of a whole capture in one stream: every performer's joints in
// each frame, some performers absent from some frames. CaptureInput checks
// a chunk whole and splits it into the performers' own frame sequences;
// FrameMap remembers which frame of the stream each of a performer's frames
// was, so labels go back under the stream's frame numbers. A one-performer
// stream is the same with one performer. No gRPC, no LibTorch: the stream
// fuzzer drives exactly this code.
#ifndef DTFCN_SERVER_SEGMENTER_CAPTURE_INPUT_H_
#define DTFCN_SERVER_SEGMENTER_CAPTURE_INPUT_H_

#include <cstdint>
#include <deque>
#include <string>
#include <vector>

#include "absl/functional/function_ref.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "dtfcn/v1/segmenter.pb.h"
#include "server/segmenter/stream_input.h"

namespace dtfcn::server {

// One performer of a config, resolved: its rig (as a one-performer config:
// frame_rate, joint_names, skeleton_map), its model and version, and how
// errors name it.
struct PerformerRig {
  v1::StreamConfig rig;
  std::string name;   // empty for a one-performer stream
  std::string field;  // "config", or "config.performers[1] (actor2)"
  std::string model;
  int64_t version = 0;
};

// The performers of `config`: the config itself when it lists none, else
// each of config.performers with the config's model where it names none.
// INVALID_ARGUMENT for joint_names or skeleton_map beside performers, an
// empty or repeated name; RESOURCE_EXHAUSTED for more than `max_performers`.
absl::StatusOr<std::vector<PerformerRig>> PerformerRigs(const v1::StreamConfig& config, int max_performers);

// A performer's frames (0, 1, ...) to the stream's frames they came in.
class FrameMap {
 public:
  // The performer's next frame is stream frame `stream_frame` (increasing).
  void Add(int64_t stream_frame);
  // The stream frame of the performer's frame `frame` (not dropped, < frames()).
  int64_t ToStream(int64_t frame) const;
  // Splits the performer's frames [first, first + n) into runs consecutive
  // in the stream: `run(offset in the range, stream frame of it, count)`.
  void ForEachRun(int64_t first, int64_t n, absl::FunctionRef<void(int64_t, int64_t, int64_t)> run) const;
  // Forgets what is only needed for frames before `frame`.
  void DropBefore(int64_t frame);
  int64_t frames() const { return frames_; }

 private:
  struct Run {
    int64_t first, stream_first, count;  // performer frames first.. at stream frames stream_first..
  };
  const Run& RunOf(int64_t frame) const;
  std::deque<Run> runs_;
  int64_t frames_ = 0;
};

// What one performer's session has not taken yet.
struct PerformerBuffer {
  std::vector<float> pending;  // model-order positions [frames, model joints, 3]
  FrameMap frames;
};

class CaptureInput {
 public:
  // `performers` in the config's order, with their names for errors.
  CaptureInput(std::vector<StreamInput> performers, std::vector<std::string> names, int64_t max_chunk_frames);
  CaptureInput() = default;

  // Checks the chunk (frame order, its absent marks, the values' count
  // against the present performers' joints, every value finite and within
  // ±kMaxCoordinate) and appends each present performer's frames to its
  // buffer (`buffers`, one per performer). INVALID_ARGUMENT naming the
  // frame, performer and joint; RESOURCE_EXHAUSTED over the chunk limit.
  // Nothing is appended unless the whole chunk is good.
  absl::Status Accept(const v1::FrameChunk& chunk, std::vector<PerformerBuffer>* buffers);

  int64_t frames_in() const { return frames_in_; }
  int num_performers() const { return static_cast<int>(performers_.size()); }
  const StreamInput& performer(int p) const { return performers_[static_cast<size_t>(p)]; }

 private:
  // " of performer 1 (actor2)" in a multi-performer stream, else "".
  std::string Whose(int p) const;
  std::vector<StreamInput> performers_;
  std::vector<std::string> names_;
  int64_t max_chunk_frames_ = 0;
  int64_t frames_in_ = 0;
};

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_SEGMENTER_CAPTURE_INPUT_H_

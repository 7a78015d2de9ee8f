// BVH (Biovision Hierarchy) reading and writing.
//
// The reader accepts any channel order per joint, position channels on any
// joint, tabs/spaces/CRLF, scientific notation and zero-length bones. Every
// error reads "<source>:<line>:<column>: <what was expected>": malformed text
// is INVALID_ARGUMENT, a size over a BvhReadOptions limit RESOURCE_EXHAUSTED
// (checked before anything is allocated for it).
#ifndef DTFCN_MODEL_IO_BVH_H_
#define DTFCN_MODEL_IO_BVH_H_

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/strings/string_view.h"
#include "absl/status/statusor.h"

namespace dtfcn {

enum class BvhChannel : uint8_t {
  kXposition, kYposition, kZposition, kXrotation, kYrotation, kZrotation
};
// "Xposition" ... "Zrotation".
absl::string_view BvhChannelName(BvhChannel channel);
inline bool IsRotation(BvhChannel c) { return c >= BvhChannel::kXrotation; }
// 0, 1, 2 for X, Y, Z.
inline int ChannelAxis(BvhChannel c) { return static_cast<int>(c) % 3; }

using Vec3 = std::array<double, 3>;

struct BvhJoint {
  std::string name;
  int parent = -1;  // index into BvhSkeleton::joints; parents precede children
  Vec3 offset{};
  std::vector<BvhChannel> channels;
  int first_channel = 0;  // column of channels[0] in a frame row
  std::optional<Vec3> end_site;  // OFFSET of an "End Site" child, if any
};

struct BvhSkeleton {
  std::vector<BvhJoint> joints;  // depth-first file order
  int num_channels = 0;
  int FindJoint(absl::string_view name) const;
};

struct BvhClip {
  BvhSkeleton skeleton;
  double frame_time = 0.0;  // seconds per frame, > 0
  int64_t num_frames = 0;
  std::vector<float> values;  // row-major [num_frames, skeleton.num_channels]
  // Recoverable oddities (e.g. a Frames: header that disagrees with the rows).
  std::vector<std::string> warnings;

  double frame_rate() const { return 1.0 / frame_time; }
  float value(int64_t frame, int column) const {
    return values[frame * skeleton.num_channels + column];
  }
};

struct BvhReadOptions {
  int max_joints = 1024;
  int max_depth = 128;
  int64_t max_frames = 1 << 24;
  int64_t max_values = int64_t{1} << 30;  // frames x channels
};

// Parses BVH text; `source` (usually the file path) prefixes error messages.
absl::StatusOr<BvhClip> ParseBvh(absl::string_view text, absl::string_view source = "<bvh>",
                                 const BvhReadOptions& options = {});
absl::StatusOr<BvhClip> ReadBvhFile(const std::string& path,
                                    const BvhReadOptions& options = {});

// Serialises a clip; numbers are written in their shortest exact form, so
// ParseBvh(WriteBvh(c)) reproduces c's offsets and values exactly.
std::string WriteBvh(const BvhClip& clip);
absl::Status WriteBvhFile(const std::string& path, const BvhClip& clip);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_IO_BVH_H_

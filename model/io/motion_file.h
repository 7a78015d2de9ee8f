// Motion files of any supported format (BVH, C3D) read into a Motion: one
// entry point for the server, the trainer's datasets and the CLI.
#ifndef DTFCN_MODEL_IO_MOTION_FILE_H_
#define DTFCN_MODEL_IO_MOTION_FILE_H_

#include <cstdint>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "model/io/motion.h"

namespace dtfcn {

enum class MotionFormat { kBvh, kC3d };

// From the extension, any case: ".bvh" or ".c3d"; INVALID_ARGUMENT otherwise.
absl::StatusOr<MotionFormat> MotionFormatOf(absl::string_view path);
bool IsMotionFile(absl::string_view path);

struct MotionReadOptions {
  int64_t max_frames = 1 << 24;
  int max_joints = 4096;  // BVH joints or C3D points
  // C3D: gaps of missing marker samples filled up to this long (C3dMotionOptions).
  double max_gap_seconds = 0.1;
  // C3D: read the frames a truncated file holds instead of refusing it.
  bool allow_truncated = false;
};

// Parses and, for BVH, runs forward kinematics. `name` (usually the path)
// prefixes every error. A file with no frames is INVALID_ARGUMENT.
absl::StatusOr<Motion> ParseMotion(absl::string_view bytes, MotionFormat format, absl::string_view name,
                                   const MotionReadOptions& options = {});
absl::StatusOr<Motion> ReadMotionFile(const std::string& path, const MotionReadOptions& options = {});

}  // namespace dtfcn

#endif  // DTFCN_MODEL_IO_MOTION_FILE_H_

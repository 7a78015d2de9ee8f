// Motion files of any supported format (BVH, C3D, ASF/AMC) read into a
// Motion: one entry point for the server, the trainer's datasets and the CLI.
#ifndef DTFCN_MODEL_IO_MOTION_FILE_H_
#define DTFCN_MODEL_IO_MOTION_FILE_H_

#include <cstdint>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "model/io/motion.h"

namespace dtfcn {

enum class MotionFormat { kBvh, kC3d, kAmc };

// From the extension, any case: ".bvh", ".c3d" or ".amc" (a take of an ASF
// skeleton); INVALID_ARGUMENT otherwise.
absl::StatusOr<MotionFormat> MotionFormatOf(absl::string_view path);
bool IsMotionFile(absl::string_view path);

struct MotionReadOptions {
  int64_t max_frames = 1 << 24;
  int max_joints = 4096;  // BVH joints or C3D points
  // C3D: gaps of missing marker samples filled up to this long (C3dMotionOptions).
  double max_gap_seconds = 0.1;
  // C3D: read the frames a truncated file holds instead of refusing it.
  bool allow_truncated = false;
  // AMC: the skeleton's file; empty = the one beside the take (FindAsfFor).
  std::string asf_path;
  // AMC: frames per second; 0 = the ASF's (120 Hz unless it says).
  double amc_frame_rate = 0;
};

// Parses and, for BVH, runs forward kinematics. `name` (usually the path)
// prefixes every error. A file with no frames is INVALID_ARGUMENT. An AMC
// needs its skeleton: ParseAmcMotion.
absl::StatusOr<Motion> ParseMotion(absl::string_view bytes, MotionFormat format, absl::string_view name,
                                   const MotionReadOptions& options = {});
// An AMC take through the text of its ASF skeleton (`asf_name` prefixes the
// skeleton's errors).
absl::StatusOr<Motion> ParseAmcMotion(absl::string_view amc, absl::string_view asf, absl::string_view name,
                                      absl::string_view asf_name, const MotionReadOptions& options = {});
// The skeleton file an AMC take is read with: options.asf_path, else the one
// beside it (FindAsfFor).
absl::StatusOr<std::string> AsfPathFor(const std::string& amc_path, const MotionReadOptions& options = {});
absl::StatusOr<Motion> ReadMotionFile(const std::string& path, const MotionReadOptions& options = {});

}  // namespace dtfcn

#endif  // DTFCN_MODEL_IO_MOTION_FILE_H_

// The wire Motion message (packed positions, BVH, C3D or AMC bytes) as a Motion.
#ifndef DTFCN_MODEL_IO_MOTION_PROTO_H_
#define DTFCN_MODEL_IO_MOTION_PROTO_H_

#include <cstdint>
#include <string>

#include "absl/status/statusor.h"
#include "dtfcn/v1/motion.pb.h"
#include "model/io/motion.h"

namespace dtfcn {

struct MotionLimits {
  // 10 minutes at 240 Hz.
  int64_t max_frames = 10 * 60 * 240;
  int max_joints = 1024;
};

// Converts a request's Motion to a Motion, enforcing the limits:
// INVALID_ARGUMENT / RESOURCE_EXHAUSTED naming the field (and, for BVH
// bytes, the line and column; for C3D, the byte or parameter).
absl::StatusOr<Motion> MotionFromProto(const v1::Motion& proto, const MotionLimits& limits);

// Puts a motion file's bytes into the field its extension names (bvh, c3d or
// amc, with the ASF at `asf_path` or beside the take in asf) and its path into
// name; INVALID_ARGUMENT for another extension.
absl::Status SetMotionFile(const std::string& path, std::string bytes, v1::Motion* proto,
                           const std::string& asf_path = "");

}  // namespace dtfcn

#endif  // DTFCN_MODEL_IO_MOTION_PROTO_H_

#include "model/io/motion_file.h"

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "model/io/asf_amc.h"
#include "model/io/bvh.h"
#include "model/io/c3d.h"
#include "model/io/kinematics.h"
#include "model/util/file_util.h"
#include "model/util/status_macros.h"

namespace dtfcn {

absl::StatusOr<MotionFormat> MotionFormatOf(absl::string_view path) {
  if (absl::EndsWithIgnoreCase(path, ".bvh")) return MotionFormat::kBvh;
  if (absl::EndsWithIgnoreCase(path, ".c3d")) return MotionFormat::kC3d;
  if (absl::EndsWithIgnoreCase(path, ".amc")) return MotionFormat::kAmc;
  return absl::InvalidArgumentError(absl::StrCat(path, ": not a motion file (.bvh, .c3d or .amc expected)"));
}

bool IsMotionFile(absl::string_view path) { return MotionFormatOf(path).ok(); }

absl::StatusOr<Motion> ParseMotion(absl::string_view bytes, MotionFormat format, absl::string_view name,
                                   const MotionReadOptions& options) {
  if (format == MotionFormat::kAmc) {
    return absl::InvalidArgumentError(absl::StrCat(name, ": an AMC take is read with its ASF skeleton"));
  }
  Motion motion;
  if (format == MotionFormat::kBvh) {
    BvhReadOptions bvh;
    bvh.max_frames = options.max_frames;
    bvh.max_joints = options.max_joints;
    ASSIGN_OR_RETURN(BvhClip clip, ParseBvh(bytes, name, bvh));
    // A skeleton-only file parses; there is nothing to segment in it.
    if (clip.num_frames == 0) return absl::InvalidArgumentError(absl::StrCat(name, ": the BVH has no frame rows"));
    ASSIGN_OR_RETURN(motion, ForwardKinematics(clip));
  } else {
    C3dReadOptions c3d;
    c3d.max_frames = options.max_frames;
    c3d.max_points = options.max_joints;
    c3d.allow_truncated = options.allow_truncated;
    ASSIGN_OR_RETURN(C3dFile file, ParseC3d(bytes, name, c3d));
    ASSIGN_OR_RETURN(motion, C3dToMotion(file, name, {.max_gap_seconds = options.max_gap_seconds}));
  }
  if (absl::Status s = ValidateMotion(motion); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(name, ": ", s.message()));
  }
  return motion;
}

absl::StatusOr<Motion> ParseAmcMotion(absl::string_view amc, absl::string_view asf, absl::string_view name,
                                      absl::string_view asf_name, const MotionReadOptions& options) {
  const AsfAmcReadOptions limits{.max_bones = options.max_joints, .max_frames = options.max_frames,
                                 .frame_rate = options.amc_frame_rate};
  ASSIGN_OR_RETURN(const AsfSkeleton skeleton, ParseAsf(asf, asf_name, limits));
  ASSIGN_OR_RETURN(Motion motion, ParseAmc(amc, skeleton, name, limits));
  if (absl::Status s = ValidateMotion(motion); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(name, ": ", s.message()));
  }
  return motion;
}

absl::StatusOr<std::string> AsfPathFor(const std::string& amc_path, const MotionReadOptions& options) {
  if (!options.asf_path.empty()) return options.asf_path;
  return FindAsfFor(amc_path);
}

absl::StatusOr<Motion> ReadMotionFile(const std::string& path, const MotionReadOptions& options) {
  ASSIGN_OR_RETURN(const MotionFormat format, MotionFormatOf(path));
  ASSIGN_OR_RETURN(std::string bytes, ReadFile(path));
  if (format == MotionFormat::kAmc) {
    ASSIGN_OR_RETURN(const std::string asf_path, AsfPathFor(path, options));
    ASSIGN_OR_RETURN(const std::string asf, ReadFile(asf_path));
    return ParseAmcMotion(bytes, asf, path, asf_path, options);
  }
  return ParseMotion(bytes, format, path, options);
}

}  // namespace dtfcn

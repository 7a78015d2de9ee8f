// Acclaim skeletons (ASF) and motions (AMC): the CMU motion-capture
// database's own format, also used by HDM05 and many labs' Vicon exports.
//
// An ASF gives units, the root's channel order and rest pose, and per bone a
// rest direction (a unit vector in the world frame), a length, a local axis
// frame (`axis ax ay az XYZ`), degrees of freedom and their limits; the
// `:hierarchy` joins bones into a tree under `root`. An AMC gives per frame
// the frame number, then one line per bone with its degrees of freedom in the
// ASF's order.
//
// Forward kinematics (Acclaim's convention): a bone's world rotation is
// parent · C · M · C⁻¹, with C its axis frame and M its frame's rotations
// composed in `dof` order (the first listed is applied first); the bone runs
// from its parent's end along world rotation · direction for its length.
// Positions keep the file's own numbers (as CMU's BVH conversion does; for
// CMU 1 unit = 1/0.45 inch). A joint of the Motion is a bone where it starts,
// so that it rotates there as a BVH joint does (`lfemur` is the hip, `ltibia`
// the knee); a bone without children ends in an End Site, "<bone>_end"
// (Motion::end_sites), as a BVH of the take has it.
//
// Every error reads "<source>:<line>: <what>": malformed text is
// INVALID_ARGUMENT, a size over a limit RESOURCE_EXHAUSTED.
#ifndef DTFCN_MODEL_IO_ASF_AMC_H_
#define DTFCN_MODEL_IO_ASF_AMC_H_

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "model/io/motion.h"

namespace dtfcn {

// One degree of freedom of a bone or of the root.
enum class AsfDof : uint8_t { kTx, kTy, kTz, kRx, kRy, kRz, kLength };

struct AsfBone {
  std::string name;
  int parent = -1;  // index into AsfSkeleton::bones; -1: the root. Parents precede children.
  std::array<double, 3> direction{};  // unit, world frame of the rest pose
  double length = 0;
  std::array<double, 3> axis{};  // the axis frame's angles, in the skeleton's angle unit
  std::array<int, 3> axis_order{0, 1, 2};  // axis applied first, second, third (0 = X)
  std::vector<AsfDof> dofs;  // in the order the AMC lists them
  std::vector<std::array<double, 2>> limits;  // one per dof, or empty
  int line = 0;  // of its `begin`
};

struct AsfSkeleton {
  std::string name;
  double mass_unit = 1;
  double length_unit = 1;  // `units length`: informative, positions keep the file's numbers
  bool degrees = true;     // `units angle deg|rad`
  double frame_rate = 120;  // `:samples-per-second`, else CMU's 120 Hz
  std::vector<AsfDof> root_order;  // the AMC root line's values (`:root order`)
  std::array<int, 3> root_axis_order{0, 1, 2};
  std::array<double, 3> root_position{};
  std::array<double, 3> root_orientation{};
  std::vector<AsfBone> bones;  // hierarchy order: parents before children

  int FindBone(absl::string_view name) const;  // -1 if none (case-insensitive, as AMC readers match)
};

struct AsfAmcReadOptions {
  int max_bones = 1024;
  int64_t max_frames = 1 << 24;
  // Frames per second of the AMC; 0: the ASF's (120 Hz unless it says).
  double frame_rate = 0;
};

absl::StatusOr<AsfSkeleton> ParseAsf(absl::string_view text, absl::string_view source = "<asf>",
                                     const AsfAmcReadOptions& options = {});

// The AMC's frames through `skeleton`: root and bone starts, and the ends of
// bones without children as End Sites. An AMC header's :DEGREES or :RADIANS must agree
// with the ASF's angle unit; without :FULLY-SPECIFIED a bone a frame leaves
// out keeps its rest pose.
absl::StatusOr<Motion> ParseAmc(absl::string_view text, const AsfSkeleton& skeleton,
                                absl::string_view source = "<amc>", const AsfAmcReadOptions& options = {});

// Where a take's skeleton is: `NN.asf` beside `NN_MM*.amc` (any case), else
// the only .asf in the take's folder. NOT_FOUND naming what was looked for.
absl::StatusOr<std::string> FindAsfFor(const std::string& amc_path);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_IO_ASF_AMC_H_

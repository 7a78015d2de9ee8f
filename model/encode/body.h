// The canonical body, and skeleton maps that put any rig's joints or markers
// onto it, so that one model serves BVH skeletons and C3D marker sets alike.
//
// A canonical frame is 18 points (CanonicalPoints()) in a fixed convention:
// +Y up, and lengths in units of the performer's leg (hip to knee plus knee
// to ankle, averaged over both legs). Both are taken from each frame alone,
// so a stream (or a resumed stream), frame by frame, sees exactly what
// Segment sees of the whole take.
//
// Map files are text, one statement per line ('#' starts a comment):
//   name plug-in-gait            the map's name (optional; default: the file name)
//   up z                         the rig's up axis: x, y, z, -x, -y, -z or auto (default)
//   left_knee = LKNE             a canonical point from one joint or marker ...
//   left_ankle = LANK LMED       ... or the mean of several
//   pelvis = "Bip01 Pelvis"      a name with blanks in it is quoted
// Every canonical point must be given exactly once. Names match a rig's
// joint names case-insensitively and ignore a "Subject:" prefix (Vicon,
// Mixamo), so "Daphnee:LKNE" and "mixamorig:LeftLeg" match LKNE and LeftLeg.
#ifndef DTFCN_MODEL_ENCODE_BODY_H_
#define DTFCN_MODEL_ENCODE_BODY_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "model/io/motion.h"

namespace dtfcn {

// The ModelCard.body of models trained on the canonical body ("" = the
// dataset's own joints, matched by exact name).
inline constexpr char kCanonicalBody[] = "canonical";

// pelvis, left/right hip, knee, ankle, toe, chest, neck, head, left/right
// shoulder, elbow, wrist.
const std::vector<std::string>& CanonicalPoints();

struct SkeletonMap {
  std::string name;
  std::string description;  // what rig it is for (built-in maps)
  // up axis: 0 = detect from the first frame, else ±1, ±2, ±3 for ±X, ±Y, ±Z.
  int up = 0;
  // Per canonical point (CanonicalPoints() order): the names averaged.
  std::vector<std::vector<std::string>> sources;
};

// Parses a map file's text; errors read "<source>:<line>: <what>".
absl::StatusOr<SkeletonMap> ParseSkeletonMap(absl::string_view text, absl::string_view source);
// The map as text that ParseSkeletonMap reads back.
std::string FormatSkeletonMap(const SkeletonMap& map);

// cmu, boxing (Debian's Boxing_Toes.bvh rig), qualisys (the ISB-style marker
// set of Qualisys.c3d), plug-in-gait (Vicon full body), mixamo, biped (3ds
// Max), canonical (the points by their own names).
const std::vector<SkeletonMap>& BuiltInSkeletonMaps();

// A map from the wire or a flag: the name of a built-in map, or a map's text.
absl::StatusOr<SkeletonMap> SkeletonMapFromSpec(absl::string_view spec, absl::string_view source);

// A map resolved against one rig's joint names: maps frames of that rig to
// canonical frames.
class BodyMapper {
 public:
  BodyMapper() = default;
  // With `map` == nullptr, the built-in map that gives the most canonical
  // points of `joint_names` (the first on a tie). INVALID_ARGUMENT when no
  // map gives every point: naming the points the best map lacks, why
  // (`unusable`, e.g. a marker's long gap) and the closest names the rig has.
  static absl::StatusOr<BodyMapper> Create(const std::vector<std::string>& joint_names,
                                           const std::vector<std::string>& unusable, const SkeletonMap* map);

  const std::string& map_name() const { return map_name_; }
  int num_inputs() const { return num_inputs_; }
  // `in` is [num_inputs, 3], `out` receives [CanonicalPoints().size(), 3].
  void MapFrame(const float* in, float* out) const;

 private:
  std::string map_name_;
  int num_inputs_ = 0;
  int up_ = 0;
  std::vector<std::vector<int>> sources_;  // per canonical point, input indices
};

// A whole take onto the canonical body (`map` as in BodyMapper::Create).
// `map_used` (if not null) receives the map's name.
absl::StatusOr<Motion> MapToCanonicalBody(const Motion& motion, const SkeletonMap* map,
                                          std::string* map_used = nullptr);

// A take on a model's joints: for a model of the canonical body (`body` ==
// kCanonicalBody) through a skeleton map, else by exact joint name
// (MapJoints); `map` and `map_used` only matter for the former.
absl::StatusOr<Motion> MapToModelBody(const Motion& motion, absl::string_view body,
                                      const std::vector<std::string>& model_joints, const SkeletonMap* map,
                                      std::string* map_used = nullptr);

// INVALID_ARGUMENT unless `body` is "" or kCanonicalBody.
absl::Status CheckBodyName(absl::string_view body);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_ENCODE_BODY_H_

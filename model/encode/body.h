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
//   pelvis = LASI RASI LPSI RPSI | LASI RASI SACR
//                                ... or the first of several such formulas
//                                that the take can give
//   pelvis = "Bip01 Pelvis"      a name with blanks in it is quoted
//   left_hip = hip_centre(LASI RASI LPSI RPSI)
//                                the hip joint centre, estimated from the
//                                pelvis markers (left and right anterior
//                                iliac spines, then one or two posterior
//                                markers): only for left_hip and right_hip
//   pelvis = pelvis_from(LeftUpLeg RightUpLeg Spine1)
//                                the pelvis a third of the way from the
//                                hips' midpoint to the chest, where the CMU
//                                skeleton has it: only for the pelvis
// Each canonical point is given at most once. The lower body (pelvis, hips,
// knees, ankles, toes) must be given: the body frame, heading and scale come
// from it. Upper-body points may be left out (lower-body marker sets).
// Names match a rig's joint names case-insensitively and ignore a "Subject:"
// prefix (Vicon, Mixamo), so "Daphnee:LKNE" and "mixamorig:LeftLeg" match
// LKNE and LeftLeg.
//
// Missing data. Per take, each point takes the first formula whose markers
// the take has; per frame, the first of those whose markers are all present
// in that frame (a marker inside one of Motion::gaps is not). An upper-body
// point no formula gives is *absent*: in the whole take (a lower-body set) or
// for a stretch. A lower-body point no formula gives in a frame leaves the
// frame *without data*. Both are bridged in the canonical take and listed in
// its gaps; what a model does with them is model/package/servable.h's.
#ifndef DTFCN_MODEL_ENCODE_BODY_H_
#define DTFCN_MODEL_ENCODE_BODY_H_

#include <cstdint>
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
// CanonicalPoints().size(), for fixed-size buffers (body_test checks it).
inline constexpr int kNumCanonicalPoints = 18;
// The first kLowerBodyPoints of CanonicalPoints() (pelvis .. right_toe) are
// the lower body every take must give; the rest are the upper body.
inline constexpr int kLowerBodyPoints = 9;

// One way a map gets a canonical point from a rig's joints or markers.
struct PointFormula {
  enum class Kind {
    kMean,       // the mean of `names`
    // The hip joint centre of the point's side from the pelvis markers
    // `names`: the left and right anterior superior iliac spines, then one or
    // two posterior markers (PSIS, or a sacrum marker). Harrington et al.
    // (J Biomech 2007): in the pelvis frame from the mid-ASIS, -0.24 PD - 9.9
    // mm forward, 0.33 PW + 7.3 mm sideways, -0.30 PW - 10.9 mm up (PW: the
    // ASIS distance, PD: the mid-ASIS to mid-posterior depth; the mm terms
    // scale with PW as for a 230 mm pelvis, so any unit works). Marker means
    // put a hip at the iliac spines' height, well above the joint, where no
    // skeleton (nor the generator) has it.
    kHipCentre,
    // The pelvis where the CMU skeleton has it (models of the canonical body
    // learnt it there): a third of the way from the midpoint of the hips
    // `names[0]`, `names[1]` to the chest `names[2]`. A rig's own root sits
    // anywhere from the hips' height (Daz, game rigs) to well above them.
    kPelvisFromHips,
  };
  Kind kind = Kind::kMean;
  std::vector<std::string> names;
  bool operator==(const PointFormula&) const = default;
};

struct SkeletonMap {
  std::string name;
  std::string description;  // what rig it is for (built-in maps)
  // up axis: 0 = detect from the first frame, else ±1, ±2, ±3 for ±X, ±Y, ±Z.
  int up = 0;
  // Per canonical point (CanonicalPoints() order): its formulas in order of
  // preference; none for an upper-body point the map does not give.
  std::vector<std::vector<PointFormula>> sources;
};

// Parses a map file's text; errors read "<source>:<line>: <what>".
absl::StatusOr<SkeletonMap> ParseSkeletonMap(absl::string_view text, absl::string_view source);
// The map as text that ParseSkeletonMap reads back.
std::string FormatSkeletonMap(const SkeletonMap& map);
// One formula as a map file writes it ("LKNE", "L_FLE L_FME", "hip_centre(LASI RASI SACR)").
std::string FormatFormula(const PointFormula& formula);

// cmu, boxing (Debian's Boxing_Toes.bvh rig), qualisys (the ISB-style marker
// set of Qualisys.c3d), plug-in-gait (Vicon full body), mixamo, biped (3ds
// Max), canonical (the points by their own names).
const std::vector<SkeletonMap>& BuiltInSkeletonMaps();

// A map from the wire or a flag: the name of a built-in map, or a map's text.
absl::StatusOr<SkeletonMap> SkeletonMapFromSpec(absl::string_view spec, absl::string_view source);
// True for "" and "auto": no map is given, BodyMapper::Create chooses one
// (so an answer's "auto" map, sent back, finds the same map again).
bool ChoosesMapAutomatically(absl::string_view spec);

// A map resolved against one rig's joint names: maps frames of that rig to
// canonical frames.
class BodyMapper {
 public:
  BodyMapper() = default;
  // With `map` == nullptr, the map that gives the whole lower body and then
  // the most upper-body points of `joint_names`: a built-in map (the first on
  // a tie), else the one found from the names and the hierarchy `parents`
  // (may be empty; AutoSkeletonMap, named "auto"). INVALID_ARGUMENT when none
  // gives the lower body: naming the points the best map lacks, why
  // (`unusable`, e.g. a marker never present) and the closest names the rig
  // has, or the two joints an automatic map could not choose between.
  static absl::StatusOr<BodyMapper> Create(const std::vector<std::string>& joint_names,
                                           const std::vector<std::string>& unusable, const SkeletonMap* map,
                                           const std::vector<int>& parents = {});
  // The map in use, as text that ParseSkeletonMap reads (to edit into a map file).
  const SkeletonMap& map() const { return map_; }
  // Whether a point takes an input at index `first` or later (an End Site after the joints).
  bool UsesInputsFrom(int first) const;
  // The first formula of point `p` (CanonicalPoints() order) whose joints the rig has, or null.
  const PointFormula* FirstFormula(int p) const;

  const std::string& map_name() const { return map_name_; }
  // Upper-body points (indices in CanonicalPoints()) the rig cannot give at all.
  const std::vector<int>& absent_points() const { return absent_; }
  // The same, by name.
  std::vector<std::string> absent_point_names() const;
  // `in` is [num_inputs, 3], `out` receives [CanonicalPoints().size(), 3].
  // `present` (num_inputs flags, or nullptr for all present) says which
  // inputs have data in this frame. A point no formula gives is NaN; so is
  // every point when a hip, knee or ankle is missing (the scale needs them).
  void MapFrame(const float* in, const uint8_t* present, float* out) const;
  void MapFrame(const float* in, float* out) const { MapFrame(in, nullptr, out); }
  // The canonical points as MapFrame finds them, before the frame is turned
  // upright and scaled: in the rig's own coordinates and units (where a
  // viewer draws them over the markers). NaN as above, per point only.
  void RigPoints(const float* in, const uint8_t* present, float* out) const;

 private:
  std::string map_name_;
  SkeletonMap map_;
  int up_ = 0;
  // Per canonical point, its formulas the rig has, with input indices.
  struct Formula {
    PointFormula::Kind kind;
    std::vector<int> inputs;
    int in_map = 0;  // its index among map_.sources[point]
  };
  std::vector<std::vector<Formula>> sources_;
  std::vector<int> absent_;
};

// A whole take onto the canonical body (`map` as in BodyMapper::Create; the
// take's End Sites are inputs after its joints).
// `map_used` (if not null) receives the map's name. Points missing in a
// frame (above) are bridged and listed in the result's gaps: per point, the
// frames it is absent; a frame without data has every point in a gap.
absl::StatusOr<Motion> MapToCanonicalBody(const Motion& motion, const SkeletonMap* map,
                                          std::string* map_used = nullptr);

// A take on a model's joints: for a model of the canonical body (`body` ==
// kCanonicalBody) through a skeleton map, else by exact joint name
// (MapJoints); `map` and `map_used` only matter for the former.
absl::StatusOr<Motion> MapToModelBody(const Motion& motion, absl::string_view body,
                                      const std::vector<std::string>& model_joints, const SkeletonMap* map,
                                      std::string* map_used = nullptr);

// What a model makes of a canonical take's gaps (MapToCanonicalBody): a
// frame in which a lower-body point is in a gap is without data (`no_data`
// receives one flag per frame, or stays empty when no frame is). Upper-body
// gaps become NaN, the encoder's absent input, for a model trained with
// absent upper bodies (`upper_body_optional`); for others they stay bridged,
// and a point absent in every frame is INVALID_ARGUMENT naming the points.
absl::Status ResolveCanonicalGaps(Motion* canonical, bool upper_body_optional, std::vector<char>* no_data);

// INVALID_ARGUMENT unless `body` is "" or kCanonicalBody.
absl::Status CheckBodyName(absl::string_view body);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_ENCODE_BODY_H_

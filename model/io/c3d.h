// C3D (biomechanics binary motion format) reading, and writing of point data.
//
// The reader handles the header, the whole parameter section (groups and
// parameters of every type, multi-dimensional character arrays, LABELS2,
// LABELS3, ... continuations), 3-D point data in integer storage (scaled by
// POINT:SCALE) and float storage, the three processor types (Intel, DEC,
// MIPS/big-endian), residual words (negative = marker missing in that
// frame), frame ranges beyond 65535 (TRIAL:ACTUAL_START_FIELD/END_FIELD) and
// the EVENT group. Analog samples are skipped, never read into memory.
//
// Every error names the source and the byte offset or parameter that is
// wrong: malformed bytes are INVALID_ARGUMENT, a size over a C3dReadOptions
// limit RESOURCE_EXHAUSTED, both checked before anything is allocated.
#ifndef DTFCN_MODEL_IO_C3D_H_
#define DTFCN_MODEL_IO_C3D_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "model/io/motion.h"

namespace dtfcn {

// Byte 4 of the parameter section.
enum class C3dProcessor : uint8_t { kIntel = 84, kDec = 85, kMips = 86 };

struct C3dParameter {
  std::string group;  // upper case, as stored
  std::string name;
  int type = 0;           // -1 character, 1 byte, 2 int16, 4 float
  std::vector<int> dims;  // as stored; empty for a scalar
  // Character parameters: one string per element of dims[1..] (each
  // dims[0] characters, trailing blanks removed). Others: every value.
  std::vector<std::string> strings;
  std::vector<double> numbers;
};

struct C3dEvent {
  std::string context;  // e.g. "Left", "Right", "General"
  std::string label;    // e.g. "Foot Strike", "Foot Off"
  double time_s = 0;    // capture time: frame f is at (f - 1) / rate
  int icon_id = 0;      // EVENT:ICON_IDS (Vicon: 1 strike, 2 off), 0 when absent
  int generic_flag = 0; // EVENT:GENERIC_FLAGS, 0 when absent
};

struct C3dFile {
  C3dProcessor processor = C3dProcessor::kIntel;
  std::vector<std::string> point_labels;  // one per point
  // Per point: the POINT parameter that lists it as a model output (ANGLES,
  // FORCES, MOMENTS, POWERS, SCALARS, REACTIONS, or a group TYPE_GROUPS
  // names), or "" for a marker. Outputs are stored as points but are no
  // positions of the body, so they take no part in skeleton maps.
  // MODELED_MARKERS (virtual markers a model placed) are positions: markers.
  std::vector<std::string> point_outputs;
  double point_rate = 0;                  // frames per second
  std::string point_units = "mm";
  // POINT:SCALE: > 0 integer storage in units of it; < 0 float storage.
  double point_scale = -1;
  int64_t first_frame = 1;  // capture frame number of frames[0] (1-based)
  int64_t num_frames = 0;   // frames read (fewer than promised only with allow_truncated)
  int analog_values_per_frame = 0;  // channels x samples per point frame (skipped)
  // Row-major [num_frames, points, 3]; a missing sample is NaN in all three.
  std::vector<float> points;
  std::vector<C3dEvent> events;
  std::vector<C3dParameter> parameters;  // every parameter, in file order
  std::vector<std::string> warnings;     // recoverable oddities

  int num_points() const { return static_cast<int>(point_labels.size()); }
  bool is_marker(int point) const { return point_outputs.empty() || point_outputs[point].empty(); }
  float at(int64_t frame, int point, int axis) const {
    return points[(frame * num_points() + point) * 3 + axis];
  }
  // nullptr when absent; names compare case-insensitively.
  const C3dParameter* FindParameter(absl::string_view group, absl::string_view name) const;
};

struct C3dReadOptions {
  int max_points = 4096;
  int64_t max_frames = 1 << 24;
  int64_t max_values = int64_t{1} << 30;  // frames x points x 3
  // A file whose data section holds fewer frames than its header promises is
  // an error naming both counts; with this set, the frames that are present
  // are read and a warning says how many were missing.
  bool allow_truncated = false;
};

absl::StatusOr<C3dFile> ParseC3d(absl::string_view bytes, absl::string_view source = "<c3d>",
                                 const C3dReadOptions& options = {});
absl::StatusOr<C3dFile> ReadC3dFile(const std::string& path, const C3dReadOptions& options = {});


// Writes point_labels, point_rate, point_units, first_frame, points (NaN =
// missing) and events as a C3D file for `processor`: float storage, or
// 16-bit integers in units of point_scale when it is positive. Other
// parameters and analog data are not written. The format's one-byte
// dimensions bound labels, units and event names to 255 characters and the
// events to 255; the caller keeps within them.
std::string WriteC3d(const C3dFile& file, C3dProcessor processor = C3dProcessor::kIntel);

struct C3dMotionOptions {
  // Gaps (runs of missing samples) up to this long are filled by linear
  // interpolation, or by the nearest present sample at either end of the take.
  double max_gap_seconds = 0.1;
};

// The markers as a Motion (joint_names = point labels, no parents); model
// outputs are left out. Short gaps are filled (above). A longer gap is
// bridged the same way, so that positions stay finite, and listed in
// Motion::gaps: a skeleton map takes that marker as missing in those frames
// (model/encode/body.h says what follows). A marker never present, unlabelled
// or with a repeated label is left out and listed in Motion::unusable_joints.
absl::StatusOr<Motion> C3dToMotion(const C3dFile& file, absl::string_view source,
                                   const C3dMotionOptions& options = {});

}  // namespace dtfcn

#endif  // DTFCN_MODEL_IO_C3D_H_

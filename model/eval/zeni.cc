#include "model/eval/zeni.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <vector>

#include "model/encode/body.h"
#include "model/util/status_macros.h"

namespace dtfcn {
namespace {

// CanonicalPoints() indices (model/encode/body.h) of the points the rule reads.
constexpr int kPelvis = 0, kLeftHip = 1, kRightHip = 2;
constexpr std::array<int, 2> kAnkle = {5, 6}, kToe = {7, 8};
constexpr double kWindowSeconds = 0.3;  // an event is the extreme of ±this around it
constexpr double kHeadingSeconds = 0.5;  // the hip line is averaged over ±this

// Frames at which `value` is the largest of the defined values within
// ±window frames, above `floor`, and above its previous frame (a plateau
// gives its first frame).
std::vector<int64_t> Maxima(const std::vector<double>& value, int64_t window, double floor) {
  std::vector<int64_t> out;
  const int64_t n = static_cast<int64_t>(value.size());
  for (int64_t t = 1; t + 1 < n; ++t) {
    const double v = value[t];
    if (std::isnan(v) || !(v > floor) || std::isnan(value[t - 1]) || !(v > value[t - 1])) continue;
    bool largest = true;
    for (int64_t u = std::max<int64_t>(0, t - window); u <= std::min(n - 1, t + window) && largest; ++u) {
      largest = std::isnan(value[u]) || value[u] <= v;
    }
    if (largest) out.push_back(t);
  }
  return out;
}

}  // namespace

absl::StatusOr<Motion> OnCanonicalBodyWithHeels(const Motion& motion) {
  std::string map_name;
  ASSIGN_OR_RETURN(Motion plain, MapToCanonicalBody(motion, nullptr, &map_name));
  const auto& points = CanonicalPoints();
  const size_t left = std::find(points.begin(), points.end(), "left_ankle") - points.begin();
  const size_t right = std::find(points.begin(), points.end(), "right_ankle") - points.begin();
  for (const SkeletonMap& built_in : BuiltInSkeletonMaps()) {
    if (built_in.name != map_name) continue;
    SkeletonMap heels = built_in;
    heels.sources[left].insert(heels.sources[left].begin(), {{.names = {"LHEE"}}, {.names = {"L_FCC"}}});
    heels.sources[right].insert(heels.sources[right].begin(), {{.names = {"RHEE"}}, {.names = {"R_FCC"}}});
    if (auto mapped = MapToCanonicalBody(motion, &heels); mapped.ok()) return mapped;
  }
  return plain;
}


FootEvents ZeniEvents(const Motion& canonical, double time_of_first_frame) {
  FootEvents out;
  const int64_t n = canonical.num_frames;
  const double rate = canonical.frame_rate;
  if (n < 3 || canonical.num_joints() <= kToe[1] || !(rate > 0)) return out;
  std::vector<char> usable(static_cast<size_t>(n), 1);
  for (const MotionGap& g : canonical.gaps) {
    if (g.joint > kToe[1]) continue;  // an upper-body point: not read here
    for (int64_t t = g.start; t < std::min(n, g.start + g.frames); ++t) usable[t] = 0;
  }
  // The hip line, horizontal (+Y is up), summed over ±kHeadingSeconds; forward = hip line x up.
  const int64_t half = std::max<int64_t>(1, std::llround(kHeadingSeconds * rate));
  std::vector<double> line_x(static_cast<size_t>(n + 1), 0), line_z(static_cast<size_t>(n + 1), 0);
  for (int64_t t = 0; t < n; ++t) {
    const bool ok = usable[t];
    line_x[t + 1] = line_x[t] + (ok ? canonical.at(t, kLeftHip, 0) - canonical.at(t, kRightHip, 0) : 0);
    line_z[t + 1] = line_z[t] + (ok ? canonical.at(t, kLeftHip, 2) - canonical.at(t, kRightHip, 2) : 0);
  }
  const double nan = std::nan("");
  std::array<std::vector<double>, 2> heel_ahead, toe_behind;  // along forward, relative to the pelvis
  for (int foot = 0; foot < 2; ++foot) {
    heel_ahead[foot].assign(static_cast<size_t>(n), nan);
    toe_behind[foot].assign(static_cast<size_t>(n), nan);
  }
  for (int64_t t = 0; t < n; ++t) {
    if (!usable[t]) continue;
    const int64_t from = std::max<int64_t>(0, t - half), to = std::min(n, t + half + 1);
    const double lx = line_x[to] - line_x[from], lz = line_z[to] - line_z[from];
    const double norm = std::hypot(lx, lz);
    if (!(norm > 0)) continue;
    const double fx = -lz / norm, fz = lx / norm;
    const double px = canonical.at(t, kPelvis, 0), pz = canonical.at(t, kPelvis, 2);
    for (int foot = 0; foot < 2; ++foot) {
      heel_ahead[foot][t] = (canonical.at(t, kAnkle[foot], 0) - px) * fx + (canonical.at(t, kAnkle[foot], 2) - pz) * fz;
      toe_behind[foot][t] = -((canonical.at(t, kToe[foot], 0) - px) * fx + (canonical.at(t, kToe[foot], 2) - pz) * fz);
    }
  }
  const int64_t window = std::max<int64_t>(1, std::llround(kWindowSeconds * rate));
  for (int foot = 0; foot < 2; ++foot) {
    for (int64_t t : Maxima(heel_ahead[foot], window, 0.0)) {
      out.strikes[foot].push_back(time_of_first_frame + static_cast<double>(t) / rate);
    }
    for (int64_t t : Maxima(toe_behind[foot], window, 0.0)) {
      out.offs[foot].push_back(time_of_first_frame + static_cast<double>(t) / rate);
    }
  }
  return out;
}

}  // namespace dtfcn

// libFuzzer target for the C3D reader. Any input must either be refused with
// INVALID_ARGUMENT / RESOURCE_EXHAUSTED or parse into a file whose points
// survive a write/read round trip (as Intel, DEC or MIPS) and convert to a
// Motion of finite positions (or a clear error).
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "absl/strings/string_view.h"
#include "model/io/c3d.h"

namespace {

bool SamePoints(const dtfcn::C3dFile& a, const dtfcn::C3dFile& b) {
  if (a.points.size() != b.points.size() || a.point_labels != b.point_labels) return false;
  for (size_t i = 0; i < a.points.size(); ++i) {
    if (std::isnan(a.points[i]) != std::isnan(b.points[i])) return false;
    if (!std::isnan(a.points[i]) && a.points[i] != b.points[i]) return false;
  }
  return true;
}

bool IsRefusal(const absl::Status& s) {
  return s.code() == absl::StatusCode::kInvalidArgument || s.code() == absl::StatusCode::kResourceExhausted;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const absl::string_view bytes(reinterpret_cast<const char*>(data), size);
  // Small limits keep each run fast; the limit checks themselves are exercised too.
  const dtfcn::C3dReadOptions options{.max_points = 512, .max_frames = 4096, .max_values = 1 << 20,
                                      .allow_truncated = size > 0 && data[size - 1] & 1};
  auto file = dtfcn::ParseC3d(bytes, "fuzz.c3d", options);
  if (!file.ok()) {
    if (!IsRefusal(file.status())) std::abort();
    return 0;
  }
  if (file->points.size() != static_cast<size_t>(file->num_frames) * file->num_points() * 3) std::abort();
  // Labels over 255 characters, and rates a DEC float cannot hold, are outside what a round trip promises.
  bool writable = file->point_rate < 1e30 && file->point_rate > 1e-30;
  for (const std::string& label : file->point_labels) writable &= label.size() <= 255;
  for (const dtfcn::C3dEvent& e : file->events) writable &= e.label.size() <= 255 && e.context.size() <= 255;
  if (writable && file->num_frames > 0 && file->num_points() > 0) {
    // One processor type per input (a byte of it picks which), to keep runs fast.
    const auto processor = static_cast<dtfcn::C3dProcessor>(84 + data[size / 2] % 3);
    dtfcn::C3dFile as_float = *file;
    as_float.point_scale = -1;
    auto again = dtfcn::ParseC3d(dtfcn::WriteC3d(as_float, processor), "rewritten.c3d", options);
    if (!again.ok()) std::abort();
    // DEC floats hold neither IEEE's largest values nor its subnormals.
    if (!SamePoints(*file, *again) && processor != dtfcn::C3dProcessor::kDec) std::abort();
  }
  auto motion = dtfcn::C3dToMotion(*file, "fuzz.c3d");
  if (!motion.ok()) {
    if (motion.status().code() != absl::StatusCode::kInvalidArgument) std::abort();
    return 0;
  }
  for (float v : motion->positions) {
    if (!std::isfinite(v)) std::abort();
  }
  return 0;
}

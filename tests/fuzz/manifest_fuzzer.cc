// libFuzzer target for dataset manifests (manifest.json). Any input is
// refused with INVALID_ARGUMENT or accepted as a manifest whose every listed
// path stays inside the dataset folder and is listed once (a sequence whose
// labels come from its C3D events lists no label file).
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <set>
#include <string>

#include "model/io/dataset.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string json(reinterpret_cast<const char*>(data), size);
  auto manifest = dtfcn::ParseManifest(json, "fuzz/manifest.json");
  if (!manifest.ok()) {
    if (manifest.status().code() != absl::StatusCode::kInvalidArgument) std::abort();
    return 0;
  }
  if (manifest->label_names().empty() || manifest->sequences().empty() || !(manifest->frame_rate() > 0)) std::abort();
  std::set<std::string> motions;
  for (const auto& seq : manifest->sequences()) {
    // Labels taken from the motion's events have no label file.
    const bool from_events = !seq.labels_from_events().empty();
    if (from_events && !seq.labels().empty()) std::abort();
    for (const std::string& p : {seq.motion(), seq.labels()}) {
      if (from_events && p.empty()) continue;
      const std::filesystem::path path(p);
      if (p.empty() || path.is_absolute()) std::abort();
      for (const auto& part : path) {
        if (part == "..") std::abort();
      }
    }
    if (!motions.insert(seq.motion()).second) std::abort();
  }
  return 0;
}

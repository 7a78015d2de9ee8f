// libFuzzer target for the label file parsers (.segments and .frames, the
// first byte picks which). Any input must either be refused with
// INVALID_ARGUMENT naming the source, or parse into labels that survive a
// format/parse round trip and the segments <-> frames conversions unchanged.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "absl/strings/match.h"
#include "absl/strings/string_view.h"
#include "model/io/labels.h"

namespace {

const dtfcn::LabelSet& Labels() {
  static const dtfcn::LabelSet* labels = new dtfcn::LabelSet(*dtfcn::LabelSet::Create(dtfcn::PaperLabelNames()));
  return *labels;
}

void CheckRefusal(const absl::Status& status, absl::string_view source) {
  if (status.code() != absl::StatusCode::kInvalidArgument || !absl::StrContains(status.message(), source)) std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const bool segments_format = data[0] & 1;
  const absl::string_view text(reinterpret_cast<const char*>(data) + 1, size - 1);
  const dtfcn::LabelSet& labels = Labels();
  if (segments_format) {
    auto segments = dtfcn::ParseSegmentsText(text, "fuzz.segments", labels);
    if (!segments.ok()) return CheckRefusal(segments.status(), "fuzz.segments"), 0;
    const std::string written = dtfcn::FormatSegmentsText(*segments, labels);
    auto again = dtfcn::ParseSegmentsText(written, "rewritten.segments", labels);
    if (!again.ok() || *again != *segments) std::abort();
    if (segments->empty() || segments->back().end > (1 << 20)) return 0;  // keep the expansion small
    auto frames = dtfcn::SegmentsToFrames(*segments, segments->back().end, labels.size());
    if (!frames.ok()) return CheckRefusal(frames.status(), ""), 0;
    if (dtfcn::FramesToSegments(*frames).size() > segments->size()) std::abort();  // runs merge, never split
    return 0;
  }
  auto frames = dtfcn::ParseFramesText(text, "fuzz.frames", labels);
  if (!frames.ok()) return CheckRefusal(frames.status(), "fuzz.frames"), 0;
  auto again = dtfcn::ParseFramesText(dtfcn::FormatFramesText(*frames, labels), "rewritten.frames", labels);
  if (!again.ok() || *again != *frames) std::abort();
  const auto runs = dtfcn::FramesToSegments(*frames);
  auto expanded = dtfcn::SegmentsToFrames(runs, static_cast<int64_t>(frames->size()), labels.size());
  if (!expanded.ok() || *expanded != *frames) std::abort();
  return 0;
}

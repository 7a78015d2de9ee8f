#include "model/io/gait.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "model/util/status_macros.h"

namespace dtfcn {

absl::StatusOr<std::vector<HeelStrike>> HeelStrikes(const std::vector<C3dEvent>& events, absl::string_view source) {
  std::vector<HeelStrike> strikes;
  for (const C3dEvent& e : events) {
    const std::string label = absl::AsciiStrToUpper(e.label);
    if (label == "LHS" || label == "RHS") {
      strikes.push_back({e.time_s, label[0] == 'L'});
    } else if (label == "FOOT STRIKE" && (absl::EqualsIgnoreCase(e.context, "left") || absl::EqualsIgnoreCase(e.context, "right"))) {
      strikes.push_back({e.time_s, absl::EqualsIgnoreCase(e.context, "left")});
    }
  }
  if (strikes.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(
        source, ": no heel-strike events (labels LHS/RHS, or Left/Right \"Foot Strike\") among its ", events.size(),
        " events"));
  }
  std::stable_sort(strikes.begin(), strikes.end(), [](const HeelStrike& a, const HeelStrike& b) { return a.time_s < b.time_s; });
  for (size_t i = 1; i < strikes.size(); ++i) {
    if (strikes[i].left == strikes[i - 1].left) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s: heel strikes at %.3f s and %.3f s are both %s: the events do not alternate (one is missing?)", source,
          strikes[i - 1].time_s, strikes[i].time_s, strikes[i].left ? "left" : "right"));
    }
  }
  return strikes;
}

int64_t FootEvents::size() const {
  int64_t n = 0;
  for (int foot = 0; foot < 2; ++foot) n += strikes[foot].size() + offs[foot].size();
  return n;
}

FootEvents FootEventsOf(const std::vector<C3dEvent>& events) {
  FootEvents out;
  for (const C3dEvent& e : events) {
    const std::string label = absl::AsciiStrToUpper(e.label);
    int foot = -1;
    bool strike = false;
    if (label == "LHS" || label == "RHS" || label == "LTO" || label == "RTO") {
      foot = label[0] == 'L' ? 0 : 1;
      strike = label[1] == 'H';
    } else if (label == "FOOT STRIKE" || label == "FOOT OFF") {
      if (absl::EqualsIgnoreCase(e.context, "left")) foot = 0;
      if (absl::EqualsIgnoreCase(e.context, "right")) foot = 1;
      strike = label == "FOOT STRIKE";
    }
    if (foot >= 0) (strike ? out.strikes : out.offs)[foot].push_back(e.time_s);
  }
  for (int foot = 0; foot < 2; ++foot) {
    std::sort(out.strikes[foot].begin(), out.strikes[foot].end());
    std::sort(out.offs[foot].begin(), out.offs[foot].end());
  }
  return out;
}

absl::StatusOr<std::vector<int>> GaitStepLabels(const C3dFile& file, absl::string_view source, int left_step,
                                                int right_step) {
  ASSIGN_OR_RETURN(const std::vector<HeelStrike> strikes, HeelStrikes(file.events, source));
  // Each heel strike at the frame nearest its time (event times are floats
  // in the file): that frame starts the next step.
  std::vector<int64_t> strike_frames;
  for (const HeelStrike& h : strikes) {
    strike_frames.push_back(std::llround(std::clamp(h.time_s * file.point_rate, -1e15, 1e15)) - (file.first_frame - 1));
  }
  std::vector<int> labels(file.num_frames);
  size_t next = 0;  // the first heel strike after the frame
  for (int64_t t = 0; t < file.num_frames; ++t) {
    while (next < strikes.size() && strike_frames[next] <= t) ++next;
    // The step ending at the next heel strike; after the last one, the other foot's.
    const bool left = next < strikes.size() ? strikes[next].left : !strikes.back().left;
    labels[t] = left ? left_step : right_step;
  }
  return labels;
}

}  // namespace dtfcn

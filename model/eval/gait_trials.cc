#include "model/eval/gait_trials.h"

#include <algorithm>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "model/encode/body.h"
#include "model/encode/encode.h"
#include "model/eval/gait_table.h"
#include "model/eval/hybrid_strikes.h"
#include "model/eval/zeni.h"
#include "model/io/c3d.h"
#include "model/io/motion_file.h"
#include "model/util/status_macros.h"

namespace dtfcn {
absl::StatusOr<GaitTrialScore> ScoreGaitTrial(const Servable& servable, const std::string& path) {
  ASSIGN_OR_RETURN(const C3dFile file, ReadC3dFile(path));
  const FootEvents truth = FootEventsOf(file.events);
  if (truth.size() == 0) return absl::NotFoundError(absl::StrCat(path, ": no foot events"));
  ASSIGN_OR_RETURN(const Motion motion, ReadMotionFile(path));
  const double first_time = static_cast<double>(file.first_frame - 1) / file.point_rate;
  GaitTrialScore score;
  score.path = path;
  score.frames = motion.num_frames;
  score.frame_rate = motion.frame_rate;
  // The model's own frames, not the labels at the file's rate: a strike is
  // placed finer than a model frame (gait_score.h).
  EncodeReport report;
  auto image = servable.Encode(motion, nullptr, &report);
  if (!image.ok()) return absl::Status(image.status().code(), absl::StrCat(path, ": ", image.status().message()));
  auto probabilities = servable.Probabilities(*image);
  if (!probabilities.ok()) {
    return absl::Status(probabilities.status().code(), absl::StrCat(path, ": ", probabilities.status().message()));
  }
  score.skeleton_map = report.skeleton_map;
  const double model_rate = servable.card().frame_rate();
  std::vector<char> no_data;  // per model frame: no step ends into a stretch without data
  if (!report.no_data.empty()) {
    for (int64_t m = 0; m < image->frames; ++m) {
      no_data.push_back(report.no_data[NearestSourceFrameOf(m, motion.frame_rate, model_rate, motion.num_frames)]);
    }
  }
  const std::vector<std::string> names(servable.card().label_names().begin(), servable.card().label_names().end());
  score.events.lab = truth;
  score.events.model =
      StrikesFromProbabilities(*probabilities, no_data, names, first_time, model_rate, motion.frame_rate);
  score.scores.model = ScoreGait(truth, score.events.model);
  auto canonical = OnCanonicalBodyWithHeels(motion);
  if (!canonical.ok()) return absl::Status(canonical.status().code(), absl::StrCat(path, ": ", canonical.status().message()));
  score.events.zeni = ZeniEvents(*canonical, first_time);
  score.scores.zeni = ScoreGait(truth, score.events.zeni);
  const double last_time = first_time + static_cast<double>(motion.num_frames - 1) / motion.frame_rate;
  score.events.hybrid = HybridStrikes(score.events.model, score.events.zeni, first_time, last_time);
  score.scores.hybrid = ScoreGait(truth, score.events.hybrid);
  return score;
}

namespace {

bool HasFootEvents(const std::string& path) {
  if (MotionFormatOf(path).value_or(MotionFormat::kBvh) != MotionFormat::kC3d) return false;
  auto file = ReadC3dFile(path);
  return file.ok() && FootEventsOf(file->events).size() > 0;
}

}  // namespace

absl::Status ScoreGaitTrialsOfFold(const Dataset& dataset, const std::vector<int>& test, ModelBundle model,
                                   v1::FoldResult* result) {
  std::unique_ptr<Servable> servable;  // built for the first C3D take
  for (int i : test) {
    const std::string& path = dataset.sequences[i].motion_path;
    if (MotionFormatOf(path).value_or(MotionFormat::kBvh) != MotionFormat::kC3d) continue;
    if (servable == nullptr) {
      ASSIGN_OR_RETURN(servable, Servable::Create(std::move(model)));
    }
    auto score = ScoreGaitTrial(*servable, path);
    if (absl::IsNotFound(score.status())) continue;  // a C3D without foot events
    RETURN_IF_ERROR(score.status());
    const std::string name = dataset.root.empty() ? path : std::filesystem::path(path).lexically_relative(dataset.root).string();
    *result->add_gait_trials() = GaitTrialToProto(name, score->scores, score->events);
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<std::string>> GaitTrialsIn(const std::string& folder) {
  std::error_code ec;
  std::vector<std::string> trials;
  for (auto it = std::filesystem::recursive_directory_iterator(folder, ec); !ec && it != std::filesystem::end(it);
       it.increment(ec)) {
    if (!it->is_regular_file()) continue;
    if (HasFootEvents(it->path().string())) trials.push_back(it->path().string());
  }
  if (ec) return absl::NotFoundError(absl::StrCat("cannot read folder ", folder, ": ", ec.message()));
  std::sort(trials.begin(), trials.end());
  return trials;
}

}  // namespace dtfcn

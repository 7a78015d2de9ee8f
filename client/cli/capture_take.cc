#include "client/cli/capture_take.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "model/io/motion_file.h"
#include "model/util/status_macros.h"

namespace dtfcn::cli {
namespace {

// Frames in which every value of the performer is lost (not finite).
std::vector<char> LostFrames(const Motion& motion) {
  std::vector<char> lost(static_cast<size_t>(motion.num_frames), 0);
  const int64_t per_frame = int64_t{motion.num_joints()} * 3;
  for (int64_t t = 0; t < motion.num_frames; ++t) {
    const float* frame = motion.positions.data() + t * per_frame;
    lost[static_cast<size_t>(t)] = std::none_of(frame, frame + per_frame, [](float v) { return std::isfinite(v); });
  }
  return lost;
}

}  // namespace

std::vector<PerformerTake> SplitBySubject(const Motion& motion, const std::string& name) {
  // Joints by prefix, in the order the prefixes first appear.
  std::vector<std::string> prefixes;
  std::map<std::string, std::vector<int>> joints_of;
  for (int j = 0; j < motion.num_joints(); ++j) {
    const std::string& joint = motion.joint_names[static_cast<size_t>(j)];
    const size_t colon = joint.rfind(':');
    const std::string prefix = colon == std::string::npos ? "" : joint.substr(0, colon);
    if (!joints_of.contains(prefix)) prefixes.push_back(prefix);
    joints_of[prefix].push_back(j);
  }
  if (prefixes.size() < 2 || joints_of.contains("")) {
    PerformerTake whole{.name = name, .motion = motion};
    whole.absent = LostFrames(motion);
    return {whole};
  }
  std::vector<PerformerTake> performers;
  for (const std::string& prefix : prefixes) {
    PerformerTake& p = performers.emplace_back();
    p.name = prefix;
    p.motion.frame_rate = motion.frame_rate;
    p.motion.num_frames = motion.num_frames;
    const std::vector<int>& joints = joints_of[prefix];
    for (int j : joints) p.motion.joint_names.push_back(motion.joint_names[static_cast<size_t>(j)].substr(prefix.size() + 1));
    p.motion.positions.reserve(static_cast<size_t>(motion.num_frames) * joints.size() * 3);
    for (int64_t t = 0; t < motion.num_frames; ++t) {
      for (int j : joints) {
        const float* at = motion.positions.data() + (t * motion.num_joints() + j) * 3;
        p.motion.positions.insert(p.motion.positions.end(), at, at + 3);
      }
    }
    p.absent = LostFrames(p.motion);
  }
  return performers;
}

absl::StatusOr<CaptureTake> ReadCapture(const std::vector<std::string>& files, const MotionReadOptions& read) {
  CaptureTake take;
  std::string first_file;
  for (const std::string& file : files) {
    // End Sites go as joints: a map may take one (a foot without a toe joint).
    ASSIGN_OR_RETURN(const Motion read_motion, ReadMotionFile(file, read));
    Motion motion = WithEndSitesAsJoints(read_motion);
    if (take.performers.empty()) {
      take.frame_rate = motion.frame_rate;
      first_file = file;
    } else if (std::abs(motion.frame_rate - take.frame_rate) > 1e-3 * take.frame_rate) {
      // 0.1 % of slack: files of one rate whose frame times were written with fewer digits.
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s is at %g frames/s but %s at %g: the performers of one capture share its rate", file, motion.frame_rate,
          first_file, take.frame_rate));
    }
    take.num_frames = std::max(take.num_frames, motion.num_frames);
    for (PerformerTake& p : SplitBySubject(motion, std::filesystem::path(file).stem().string())) {
      take.performers.push_back(std::move(p));
    }
  }
  // Unique names, and the absent marks over the whole capture.
  std::map<std::string, int> seen;
  for (PerformerTake& p : take.performers) {
    if (int n = ++seen[p.name]; n > 1) p.name = absl::StrCat(p.name, "_", n);
    p.absent.resize(static_cast<size_t>(take.num_frames), 1);
  }
  return take;
}

void AppendCaptureFrames(const CaptureTake& take, int64_t first, int64_t n, v1::FrameChunk* chunk) {
  chunk->set_first_frame(first);
  bool any_absent = false;
  for (int64_t t = first; t < first + n; ++t) {
    for (const PerformerTake& p : take.performers) {
      if (p.absent[static_cast<size_t>(t)]) {
        any_absent = true;
        continue;
      }
      const int64_t per_frame = int64_t{p.motion.num_joints()} * 3;
      const float* at = p.motion.positions.data() + t * per_frame;
      chunk->mutable_positions()->Add(at, at + per_frame);
    }
  }
  if (!any_absent) return;
  for (int64_t t = first; t < first + n; ++t) {
    for (const PerformerTake& p : take.performers) chunk->add_absent(p.absent[static_cast<size_t>(t)] != 0);
  }
}

void AddPerformers(const CaptureTake& take, v1::StreamConfig* config) {
  for (const PerformerTake& p : take.performers) {
    v1::StreamPerformer* performer = config->add_performers();
    performer->set_name(p.name);
    for (const std::string& j : p.motion.joint_names) performer->add_joint_names(j);
    for (int parent : p.motion.parents) performer->add_joint_parents(parent);
  }
}

}  // namespace dtfcn::cli

#include "client/cli/data_commands.h"

#include <algorithm>
#include <filesystem>
#include <map>
#include <optional>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "client/cli/exit_code.h"
#include "model/encode/auto_map.h"
#include "model/encode/body.h"
#include "model/io/asf_amc.h"
#include "model/io/c3d.h"
#include "model/io/dataset.h"
#include "model/io/kinematics.h"
#include "model/io/motion_file.h"
#include "model/util/file_util.h"
#include "model/util/status_macros.h"

namespace dtfcn::cli {

absl::Status RunSynth(const SynthCommandOptions& options, std::ostream& out) {
  if (options.out_dir.empty()) return UsageError("--out DIR is required");
  if (options.synth.num_sequences < 1) return UsageError("--sequences must be >= 1");
  SynthOptions synth = options.synth;
  if (absl::StatusOr<std::vector<std::string>> labels = SynthLabelNames(synth); !labels.ok()) {
    return UsageError(std::string(labels.status().message()));
  }
  if (!options.template_bvh.empty()) {
    ASSIGN_OR_RETURN(BvhClip clip, ReadBvhFile(options.template_bvh));
    synth.skeleton = std::move(clip.skeleton);
  }
  RETURN_IF_ERROR(WriteSynthDataset(options.out_dir, synth, options.command_line));
  return RunDatasetSummary(options.out_dir, out);
}

namespace {

// The map a model of the canonical body would use for this rig (the one
// asked for, else the best fit), which joints give each point, or why none fits.
absl::Status PrintSkeletonMapChoice(const std::string& file, const Motion& take, const InspectCommandOptions& options,
                                    std::ostream& out) {
  const Motion motion = WithEndSitesAsJoints(take);
  std::optional<SkeletonMap> asked;
  if (!ChoosesMapAutomatically(options.skeleton_map)) {
    ASSIGN_OR_RETURN(asked, SkeletonMapFromSpec(options.skeleton_map, "--skeleton_map"));
  }
  auto mapper =
      BodyMapper::Create(motion.joint_names, motion.unusable_joints, asked ? &*asked : nullptr, motion.parents);
  if (!mapper.ok()) {
    out << "  skeleton map: none fits: " << mapper.status().message() << "\n";
    if (!options.write_map.empty()) return mapper.status();
    return absl::OkStatus();
  }
  const std::vector<std::string> absent = mapper->absent_point_names();
  if (absent.empty()) {
    out << "  skeleton map: " << mapper->map_name() << " (all " << CanonicalPoints().size() << " canonical points)\n";
  } else {
    out << "  skeleton map: " << mapper->map_name() << " (" << CanonicalPoints().size() - absent.size() << " of "
        << CanonicalPoints().size() << " canonical points; absent: " << absl::StrJoin(absent, ", ") << ")\n";
  }
  // Each point from its first formula the rig has: what the map found.
  std::vector<std::string> points;
  const SkeletonMap& map = mapper->map();
  for (size_t p = 0; p < map.sources.size(); ++p) {
    if (const PointFormula* formula = mapper->FirstFormula(static_cast<int>(p))) {
      points.push_back(absl::StrCat(CanonicalPoints()[p], " = ", FormatFormula(*formula)));
    }
  }
  out << "    " << absl::StrJoin(points, ", ") << "\n";
  if (!options.write_map.empty()) {
    // A found map is named for the take, so that answers name it apart from "auto".
    SkeletonMap named = map;
    if (named.name == kAutoMapName) named.name = std::filesystem::path(file).stem().string();
    RETURN_IF_ERROR(WriteFileAtomically(options.write_map, FormatSkeletonMap(named)));
    out << "  wrote the map to " << options.write_map << " (edit it, then pass it as --skeleton_map)\n";
  }
  return absl::OkStatus();
}

absl::Status InspectC3d(const std::string& file, const InspectCommandOptions& options, std::ostream& out) {
  ASSIGN_OR_RETURN(const C3dFile c3d, ReadC3dFile(file, {.allow_truncated = options.allow_truncated}));
  ASSIGN_OR_RETURN(const Motion motion, C3dToMotion(c3d, file));
  static constexpr const char* kProcessor[] = {"Intel", "DEC", "MIPS"};
  int markers = 0;
  std::map<std::string, int> outputs;  // per POINT group, e.g. ANGLES
  for (int j = 0; j < c3d.num_points(); ++j) {
    if (c3d.is_marker(j)) ++markers;
    else ++outputs[c3d.point_outputs[j]];
  }
  out << absl::StreamFormat("%s: C3D (%s, %s storage), %d markers (%d usable), %d frames at %.3f Hz (%.2f s) from "
                            "frame %d, units %s, %d analog values per frame (skipped)\n",
                            file, kProcessor[static_cast<int>(c3d.processor) - 84],
                            c3d.point_scale < 0 ? "float" : "integer", markers, motion.num_joints(),
                            c3d.num_frames, c3d.point_rate, c3d.num_frames / c3d.point_rate, c3d.first_frame,
                            c3d.point_units, c3d.analog_values_per_frame);
  for (const C3dEvent& e : c3d.events) {
    out << absl::StreamFormat("  event %s%s%s at %.3f s\n", e.context, e.context.empty() ? "" : " ", e.label,
                              e.time_s);
  }
  if (!outputs.empty()) {
    std::vector<std::string> parts;
    for (const auto& [group, n] : outputs) parts.push_back(absl::StrCat(n, " ", absl::AsciiStrToLower(group)));
    out << "  model outputs stored as points (not markers): " << absl::StrJoin(parts, ", ") << "\n";
  }
  for (const std::string& why : motion.unusable_joints) out << "  unusable: " << why << "\n";
  for (const MotionGap& g : motion.gaps) {
    out << absl::StreamFormat("  gap: %s missing for %d frames (%.3f s) from frame %d\n", motion.joint_names[g.joint],
                              g.frames, g.frames / c3d.point_rate, c3d.first_frame + g.start);
  }
  RETURN_IF_ERROR(PrintSkeletonMapChoice(file, motion, options, out));
  for (const std::string& warning : c3d.warnings) out << "  warning: " << warning << "\n";
  return absl::OkStatus();
}

absl::Status InspectAmc(const std::string& file, const InspectCommandOptions& options, std::ostream& out) {
  const MotionReadOptions read{.asf_path = options.asf};
  ASSIGN_OR_RETURN(const std::string asf_path, AsfPathFor(file, read));
  ASSIGN_OR_RETURN(const std::string asf_text, ReadFile(asf_path));
  ASSIGN_OR_RETURN(const AsfSkeleton skeleton, ParseAsf(asf_text, asf_path));
  ASSIGN_OR_RETURN(const std::string amc_text, ReadFile(file));
  ASSIGN_OR_RETURN(const Motion motion, ParseAmcMotion(amc_text, asf_text, file, asf_path));
  out << absl::StreamFormat("%s: AMC of skeleton %s ('%s', %d bones, units length %g, angles in %s), %d joints, "
                            "%d frames at %.3f Hz (%.2f s)\n",
                            file, asf_path, skeleton.name, skeleton.bones.size(), skeleton.length_unit,
                            skeleton.degrees ? "degrees" : "radians", motion.num_joints(), motion.num_frames,
                            motion.frame_rate, motion.num_frames / motion.frame_rate);
  out << absl::StreamFormat("  root at frame 0: (%.3f, %.3f, %.3f)\n", motion.at(0, 0, 0), motion.at(0, 0, 1),
                            motion.at(0, 0, 2));
  return PrintSkeletonMapChoice(file, motion, options, out);
}

}  // namespace

absl::Status RunMaps(const std::vector<std::string>& names, std::ostream& out) {
  if (names.empty()) {
    out << absl::StreamFormat("%-14s %s\n", "map", "rig");
    for (const SkeletonMap& map : BuiltInSkeletonMaps()) out << absl::StreamFormat("%-14s %s\n", map.name, map.description);
    out << "\ncanonical points: " << absl::StrJoin(CanonicalPoints(), " ") << "\n";
    return absl::OkStatus();
  }
  for (const std::string& name : names) {
    ASSIGN_OR_RETURN(const SkeletonMap map, SkeletonMapFromSpec(name, "dtfcn maps"));
    out << FormatSkeletonMap(map);
  }
  return absl::OkStatus();
}

absl::Status RunInspect(const std::vector<std::string>& files, const InspectCommandOptions& options,
                        std::ostream& out) {
  if (files.empty()) return UsageError("inspect needs at least one BVH, C3D or AMC file");
  if (!options.write_map.empty() && files.size() != 1) return UsageError("--write_map writes the map of one take");
  for (const std::string& file : files) {
    ASSIGN_OR_RETURN(const MotionFormat format, MotionFormatOf(file));
    if (format == MotionFormat::kC3d) {
      RETURN_IF_ERROR(InspectC3d(file, options, out));
      continue;
    }
    if (format == MotionFormat::kAmc) {
      RETURN_IF_ERROR(InspectAmc(file, options, out));
      continue;
    }
    ASSIGN_OR_RETURN(BvhClip clip, ReadBvhFile(file));
    ASSIGN_OR_RETURN(Motion motion, ForwardKinematics(clip));
    out << absl::StreamFormat("%s: %d joints, %d channels, %d frames at %.3f Hz (%.2f s)\n", file,
                              motion.num_joints(), clip.skeleton.num_channels, motion.num_frames,
                              motion.frame_rate, motion.num_frames / motion.frame_rate);
    if (motion.num_frames > 0) {
      out << absl::StreamFormat("  root '%s' at frame 0: (%.3f, %.3f, %.3f)\n",
                                motion.joint_names[0], motion.at(0, 0, 0), motion.at(0, 0, 1),
                                motion.at(0, 0, 2));
    }
    RETURN_IF_ERROR(PrintSkeletonMapChoice(file, motion, options, out));
    for (const std::string& warning : clip.warnings) out << "  warning: " << warning << "\n";
  }
  return absl::OkStatus();
}

absl::Status RunDatasetSummary(const std::string& dir, std::ostream& out) {
  ASSIGN_OR_RETURN(Dataset dataset, LoadDataset(dir));
  std::vector<int64_t> frames_per_label(dataset.labels.size(), 0);
  std::vector<int64_t> segments_per_label(dataset.labels.size(), 0);
  for (const LabeledSequence& seq : dataset.sequences) {
    for (int label : seq.labels) ++frames_per_label[label];
    for (const LabeledSegment& s : FramesToSegments(seq.labels)) ++segments_per_label[s.label];
  }
  const int64_t total = dataset.num_frames();
  out << absl::StreamFormat("dataset %s: %d sequences, %d frames (%.1f min) at %.3f Hz, %d joints\n",
                            dataset.name, dataset.sequences.size(), total,
                            total / dataset.frame_rate / 60.0, dataset.frame_rate,
                            dataset.sequences.front().motion.num_joints());
  out << absl::StreamFormat("fingerprint sha256:%s\n", dataset.fingerprint);
  out << absl::StreamFormat("%-18s %9s %7s %9s\n", "label", "frames", "share", "segments");
  for (int k = 0; k < dataset.labels.size(); ++k) {
    out << absl::StreamFormat("%-18s %9d %6.1f%% %9d\n", dataset.labels.name(k), frames_per_label[k],
                              total ? 100.0 * frames_per_label[k] / total : 0.0, segments_per_label[k]);
  }
  return absl::OkStatus();
}

}  // namespace dtfcn::cli

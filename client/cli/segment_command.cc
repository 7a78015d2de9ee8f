#include "client/cli/segment_command.h"

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "google/protobuf/util/json_util.h"
#include "model/io/motion_file.h"
#include "model/io/motion_proto.h"
#include "model/util/file_util.h"
#include "model/util/status_macros.h"

namespace dtfcn::cli {

absl::Status RunSegment(const std::vector<std::string>& files, const SegmentCommandOptions& options,
                        std::ostream& out) {
  if (files.empty()) return absl::InvalidArgumentError("usage: dtfcn segment FILE.bvh|FILE.c3d... [--server HOST:PORT]");
  if (options.format != "table" && options.format != "json" && options.format != "csv") {
    return absl::InvalidArgumentError("--format must be table, json or csv");
  }
  ASSIGN_OR_RETURN(client::SegmenterClient segmenter, client::SegmenterClient::Create(options.server));
  if (options.format == "csv") out << "file,start_frame,end_frame,start_s,end_s,label,confidence\n";
  for (const std::string& file : files) {
    ASSIGN_OR_RETURN(std::string bytes, ReadFile(file));
    ASSIGN_OR_RETURN(const MotionFormat format, MotionFormatOf(file));
    // Rate of the file, to print times; the server parses the file itself.
    double rate = 0;
    if (auto motion = ParseMotion(bytes, format, file); motion.ok()) rate = motion->frame_rate;
    v1::SegmentRequest request;
    request.set_model(options.model);
    request.set_version(options.version);
    request.set_include_probabilities(options.probabilities);
    request.set_skeleton_map(options.skeleton_map);
    RETURN_IF_ERROR(SetMotionFile(file, std::move(bytes), request.mutable_motion()));
    absl::StatusOr<v1::SegmentResponse> response = segmenter.Segment(request);
    if (!response.ok()) return absl::Status(response.status().code(), absl::StrCat(file, ": ", response.status().message()));
    auto seconds = [&](int64_t frame) { return rate > 0 ? static_cast<double>(frame) / rate : 0.0; };
    if (options.format == "json") {
      v1::SegmentResponse brief = *response;
      brief.clear_frame_labels();
      std::string json;
      google::protobuf::util::JsonPrintOptions print;
      print.preserve_proto_field_names = true;
      (void)google::protobuf::util::MessageToJsonString(brief, &json, print);
      out << "{\"file\":\"" << file << "\",\"result\":" << json << "}\n";
      continue;
    }
    if (options.format == "csv") {
      for (const v1::Segment& s : response->segments()) {
        out << absl::StreamFormat("%s,%d,%d,%.3f,%.3f,%s,%.4f\n", file, s.start_frame(), s.end_frame(),
                                  seconds(s.start_frame()), seconds(s.end_frame()), s.label(), s.confidence());
      }
      continue;
    }
    const std::string map = response->skeleton_map().empty() ? "" : absl::StrCat(", skeleton map ", response->skeleton_map());
    out << absl::StreamFormat("%s: %d frames, model %s version %d%s, %d segments\n", file, response->num_frames(),
                              response->model(), response->version(), map, response->segments_size());
    out << absl::StreamFormat("  %8s %8s %9s %9s  %-18s %s\n", "start", "end", "start_s", "end_s", "label",
                              "confidence");
    for (const v1::Segment& s : response->segments()) {
      out << absl::StreamFormat("  %8d %8d %9.2f %9.2f  %-18s %.2f\n", s.start_frame(), s.end_frame(),
                                seconds(s.start_frame()), seconds(s.end_frame()), s.label(), s.confidence());
    }
  }
  return absl::OkStatus();
}

}  // namespace dtfcn::cli

#include "client/cli/segment_command.h"

#include <chrono>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "dtfcn/v1/segmenter.grpc.pb.h"
#include "google/protobuf/util/json_util.h"
#include "grpcpp/grpcpp.h"
#include "model/io/bvh.h"
#include "model/util/file_util.h"
#include "model/util/status_macros.h"

namespace dtfcn::cli {

absl::Status RunSegment(const std::vector<std::string>& files, const SegmentCommandOptions& options,
                        std::ostream& out) {
  if (files.empty()) return absl::InvalidArgumentError("usage: dtfcn segment FILE.bvh... [--server HOST:PORT]");
  if (options.format != "table" && options.format != "json") {
    return absl::InvalidArgumentError("--format must be table or json");
  }
  auto channel = grpc::CreateChannel(options.server, grpc::InsecureChannelCredentials());
  auto stub = v1::Segmenter::NewStub(channel);
  for (const std::string& file : files) {
    ASSIGN_OR_RETURN(std::string bytes, ReadFile(file));
    // Rate of the file, to print times; the server parses the file itself.
    double rate = 0;
    if (auto clip = ParseBvh(bytes, file); clip.ok()) rate = clip->frame_rate();
    v1::SegmentRequest request;
    request.set_model(options.model);
    request.set_version(options.version);
    request.mutable_motion()->set_bvh(bytes);
    request.mutable_motion()->set_name(file);
    v1::SegmentResponse response;
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() +
                     std::chrono::milliseconds(static_cast<int64_t>(options.deadline_seconds * 1000)));
    const grpc::Status status = stub->Segment(&ctx, request, &response);
    if (!status.ok()) {
      std::string hint;
      if (status.error_code() == grpc::StatusCode::UNAVAILABLE) {
        hint = absl::StrCat(" (is dtfcn-server running at ", options.server, "? see --server)");
      }
      return absl::Status(static_cast<absl::StatusCode>(status.error_code()),
                          absl::StrCat(file, ": ", status.error_message(), hint));
    }
    if (options.format == "json") {
      v1::SegmentResponse brief = response;
      brief.clear_frame_labels();
      std::string json;
      google::protobuf::util::JsonPrintOptions print;
      print.preserve_proto_field_names = true;
      (void)google::protobuf::util::MessageToJsonString(brief, &json, print);
      out << "{\"file\":\"" << file << "\",\"result\":" << json << "}\n";
      continue;
    }
    out << absl::StreamFormat("%s: %d frames, model %s version %d, %d segments\n", file, response.num_frames(),
                              response.model(), response.version(), response.segments_size());
    out << absl::StreamFormat("  %8s %8s %9s %9s  %-18s %s\n", "start", "end", "start_s", "end_s", "label",
                              "confidence");
    for (const v1::Segment& s : response.segments()) {
      out << absl::StreamFormat("  %8d %8d %9.2f %9.2f  %-18s %.2f\n", s.start_frame(), s.end_frame(),
                                rate > 0 ? s.start_frame() / rate : 0.0, rate > 0 ? s.end_frame() / rate : 0.0,
                                s.label(), s.confidence());
    }
  }
  return absl::OkStatus();
}

}  // namespace dtfcn::cli

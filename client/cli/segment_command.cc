#include "client/cli/segment_command.h"

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "client/cli/exit_code.h"
#include "client/cli/output_format.h"
#include "client/cli/proto_json.h"
#include "model/util/status_macros.h"

namespace dtfcn::cli {
namespace {

void PrintTable(const v1::TakeRecord& r, std::ostream& out) {
  std::string map = r.skeleton_map().empty() ? "" : absl::StrCat(", skeleton map ", r.skeleton_map());
  if (!r.absent_points().empty()) absl::StrAppend(&map, " (absent: ", absl::StrJoin(r.absent_points(), ", "), ")");
  const std::string unknown = r.has_unknown_fraction()
                                  ? absl::StrFormat(", %.1f%% unknown to the model", 100 * r.unknown_fraction())
                                  : "";
  out << absl::StreamFormat("%s: %d frames at %g Hz, model %s version %d%s, %d segments%s\n", r.file(), r.num_frames(),
                            r.frame_rate(), r.model(), r.version(), map, r.segments_size(), unknown);
  out << absl::StreamFormat("  %8s %8s %9s %9s  %-18s %s\n", "start", "end", "start_s", "end_s", "label", "confidence");
  for (const v1::TakeSegment& s : r.segments()) {
    out << absl::StreamFormat("  %8d %8d %9.2f %9.2f  %-18s %.2f\n", s.start_frame(), s.end_frame(), s.start_s(),
                              s.end_s(), s.label(), s.confidence());
  }
}

void PrintCsv(const v1::TakeRecord& r, std::ostream& out) {
  for (const v1::TakeSegment& s : r.segments()) {
    out << absl::StreamFormat("%s,%d,%d,%.3f,%.3f,%s,%.4f\n", CsvField(r.file()), s.start_frame(), s.end_frame(),
                              s.start_s(), s.end_s(), CsvField(s.label()), s.confidence());
  }
}

}  // namespace

absl::Status RunSegment(const std::vector<std::string>& files, const SegmentCommandOptions& options,
                        std::ostream& out, std::ostream& err) {
  if (files.empty()) return UsageError("usage: dtfcn segment FILE.bvh|FILE.c3d|FILE.amc... [--server HOST:PORT]");
  RETURN_IF_ERROR(CheckFormat(options.format, /*csv=*/true, "segment"));
  if (options.take.probabilities && options.format != "json") return UsageError("--probabilities needs --format json");
  ASSIGN_OR_RETURN(client::SegmenterClient segmenter, client::SegmenterClient::Create(options.server));
  if (options.format == "csv") out << "file,start_frame,end_frame,start_s,end_s,label,confidence\n";
  int failed = 0;
  for (const std::string& file : files) {
    absl::StatusOr<v1::TakeRecord> record = SegmentTake(segmenter, options.take, file);
    if (!record.ok()) {
      const absl::Status status(record.status().code(), absl::StrCat(file, ": ", record.status().message()));
      if (files.size() == 1 || absl::IsUnavailable(status)) return status;  // no server: the others would fail too
      err << "dtfcn: " << status.message() << std::endl;
      ++failed;
      continue;
    }
    if (options.format == "json") {
      out << ToJson(*record) << "\n";
    } else if (options.format == "csv") {
      PrintCsv(*record, out);
    } else {
      PrintTable(*record, out);
    }
    out.flush();
  }
  if (failed > 0) return absl::DataLossError(absl::StrCat(failed, " of ", files.size(), " files could not be segmented"));
  return absl::OkStatus();
}

}  // namespace dtfcn::cli

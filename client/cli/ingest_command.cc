#include "client/cli/ingest_command.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <set>
#include <thread>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "google/protobuf/util/json_util.h"
#include "model/io/motion_file.h"
#include "model/io/motion_proto.h"
#include "model/util/file_util.h"
#include "model/util/status_macros.h"

namespace dtfcn::cli {
namespace {

namespace fs = std::filesystem;

// Files an earlier run wrote to the output already (their "file" field).
std::set<std::string> DoneFiles(const std::string& path) {
  std::set<std::string> done;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    v1::IngestRecord record;
    if (google::protobuf::util::JsonStringToMessage(line, &record).ok() && !record.file().empty()) done.insert(record.file());
  }
  return done;
}

// Every motion file (.bvh, .c3d, any case) under `dir`, sorted.
std::vector<std::string> ListTakes(const std::string& dir) {
  std::vector<std::string> files;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(dir, ec); it != fs::recursive_directory_iterator(); it.increment(ec)) {
    if (it->is_regular_file(ec) && IsMotionFile(it->path().string())) {
      files.push_back(it->path().string());
    }
  }
  std::sort(files.begin(), files.end());
  return files;
}

// One take through the server, as the JSON line of its IngestRecord.
absl::StatusOr<std::string> SegmentToRecord(const client::SegmenterClient& segmenter, const std::string& model,
                                            const std::string& skeleton_map, const std::string& file) {
  ASSIGN_OR_RETURN(std::string bytes, ReadFile(file));
  v1::SegmentRequest request;
  request.set_model(model);
  request.set_skeleton_map(skeleton_map);
  RETURN_IF_ERROR(SetMotionFile(file, std::move(bytes), request.mutable_motion()));
  ASSIGN_OR_RETURN(const v1::SegmentResponse response, segmenter.Segment(request));  // retried while UNAVAILABLE
  v1::IngestRecord record;
  record.set_file(file);
  record.set_model(response.model());
  record.set_version(response.version());
  record.set_num_frames(response.num_frames());
  *record.mutable_segments() = response.segments();
  google::protobuf::util::JsonPrintOptions print;
  print.preserve_proto_field_names = true;
  std::string line;
  if (!google::protobuf::util::MessageToJsonString(record, &line, print).ok()) {
    return absl::InternalError("cannot print the record as JSON");
  }
  return line;
}

// The output file and the progress line, shared by the workers.
class IngestSink {
 public:
  IngestSink(std::ofstream& sink, std::ostream& out, size_t total, bool progress_bar)
      : sink_(sink), out_(out), total_(total), progress_bar_(progress_bar), start_(Clock::now()) {}

  void Finished(const std::string& file, const absl::StatusOr<std::string>& record) {
    std::lock_guard lock(mu_);
    if (record.ok()) {
      sink_ << *record << "\n";
      sink_.flush();  // a killed run keeps every finished file
    } else {
      failures_.push_back(absl::StrCat(file, ": ", record.status().message()));
    }
    ++finished_;
    Report();
  }
  // After the workers have ended.
  const std::vector<std::string>& failures() const { return failures_; }

 private:
  using Clock = std::chrono::steady_clock;
  void Report() {
    const double seconds = std::chrono::duration<double>(Clock::now() - start_).count();
    const double rate = seconds > 0 ? static_cast<double>(finished_) / seconds : 0;
    const double eta = rate > 0 ? static_cast<double>(total_ - finished_) / rate : 0;
    const std::string line = absl::StrFormat("%d/%d files, %.1f files/s, ETA %.0f s, %d failed", finished_, total_,
                                             rate, eta, failures_.size());
    if (progress_bar_) {
      const int width = 30, filled = total_ == 0 ? width : static_cast<int>(width * finished_ / total_);
      out_ << "\r[" << std::string(filled, '#') << std::string(width - filled, ' ') << "] " << line << std::flush;
    } else if (finished_ == total_ || finished_ % 50 == 0) {
      out_ << "ingest: " << line << "\n";
    }
  }

  std::mutex mu_;
  std::ofstream& sink_;
  std::ostream& out_;
  const size_t total_;
  const bool progress_bar_;
  const Clock::time_point start_;
  std::vector<std::string> failures_;
  size_t finished_ = 0;
};

}  // namespace

absl::Status RunIngest(const std::string& dir, const IngestCommandOptions& options, std::ostream& out) {
  if (options.out_path.empty()) return absl::InvalidArgumentError("ingest needs --out FILE.jsonl");
  if (options.jobs < 1) return absl::InvalidArgumentError("--jobs must be at least 1");
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return absl::NotFoundError(absl::StrCat(dir, " is not a folder"));
  const std::vector<std::string> files = ListTakes(dir);
  const std::set<std::string> done = DoneFiles(options.out_path);
  std::vector<std::string> todo;
  for (const std::string& f : files) {
    if (!done.contains(f)) todo.push_back(f);
  }
  out << absl::StreamFormat("ingest: %d motion files under %s, %d done by an earlier run, %d to segment with %d jobs\n",
                            files.size(), dir, files.size() - todo.size(), todo.size(), options.jobs);
  client::ConnectOptions connect = options.server;
  connect.retry_for = absl::Seconds(options.reconnect_seconds);
  ASSIGN_OR_RETURN(client::SegmenterClient segmenter, client::SegmenterClient::Create(connect));
  std::ofstream file_sink(options.out_path, std::ios::app);
  if (!file_sink) return absl::UnavailableError(absl::StrCat("cannot append to ", options.out_path));

  IngestSink sink(file_sink, out, todo.size(), options.progress_bar);
  std::atomic<size_t> next{0};
  std::vector<std::thread> workers;
  for (int j = 0; j < std::min<int>(options.jobs, static_cast<int>(std::max<size_t>(todo.size(), 1))); ++j) {
    workers.emplace_back([&] {
      for (size_t i = next++; i < todo.size(); i = next++) {
        sink.Finished(todo[i], SegmentToRecord(segmenter, options.model, options.skeleton_map, todo[i]));
      }
    });
  }
  for (std::thread& w : workers) w.join();
  if (options.progress_bar) out << "\n";
  if (todo.empty()) out << "ingest: nothing to do\n";
  if (const std::vector<std::string>& failures = sink.failures(); !failures.empty()) {
    out << absl::StreamFormat("ingest: %d file(s) failed (rerun the same command to retry just these):\n", failures.size());
    for (const std::string& f : failures) out << "  " << f << "\n";
    return absl::DataLossError(absl::StrCat(failures.size(), " of ", todo.size(), " files could not be segmented"));
  }
  out << absl::StreamFormat("ingest: %d files segmented into %s\n", todo.size(), options.out_path);
  return absl::OkStatus();
}

}  // namespace dtfcn::cli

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

}  // namespace

absl::Status RunIngest(const std::string& dir, const IngestCommandOptions& options, std::ostream& out) {
  using Clock = std::chrono::steady_clock;
  if (options.out_path.empty()) return absl::InvalidArgumentError("ingest needs --out FILE.jsonl");
  if (options.jobs < 1) return absl::InvalidArgumentError("--jobs must be at least 1");
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return absl::NotFoundError(absl::StrCat(dir, " is not a folder"));
  std::vector<std::string> files;
  for (auto it = fs::recursive_directory_iterator(dir, ec); it != fs::recursive_directory_iterator(); it.increment(ec)) {
    if (it->is_regular_file() && absl::AsciiStrToLower(it->path().extension().string()) == ".bvh") {
      files.push_back(it->path().string());
    }
  }
  std::sort(files.begin(), files.end());
  const std::set<std::string> done = DoneFiles(options.out_path);
  std::vector<std::string> todo;
  for (const std::string& f : files) {
    if (!done.contains(f)) todo.push_back(f);
  }
  out << absl::StreamFormat("ingest: %d BVH files under %s, %d done by an earlier run, %d to segment with %d jobs\n",
                            files.size(), dir, files.size() - todo.size(), todo.size(), options.jobs);
  client::ConnectOptions connect = options.server;
  connect.retry_for = absl::Seconds(options.reconnect_seconds);
  ASSIGN_OR_RETURN(client::SegmenterClient segmenter, client::SegmenterClient::Create(connect));
  std::ofstream sink(options.out_path, std::ios::app);
  if (!sink) return absl::UnavailableError(absl::StrCat("cannot append to ", options.out_path));

  std::mutex mu;  // guards sink, out, failures, finished
  std::vector<std::string> failures;
  size_t finished = 0;
  std::atomic<size_t> next{0};
  const Clock::time_point start = Clock::now();
  auto report = [&] {  // under mu
    const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
    const double rate = seconds > 0 ? static_cast<double>(finished) / seconds : 0;
    const double eta = rate > 0 ? static_cast<double>(todo.size() - finished) / rate : 0;
    const std::string line = absl::StrFormat("%d/%d files, %.1f files/s, ETA %.0f s, %d failed", finished, todo.size(),
                                             rate, eta, failures.size());
    if (options.progress_bar) {
      const int width = 30, filled = todo.empty() ? width : static_cast<int>(width * finished / todo.size());
      out << "\r[" << std::string(filled, '#') << std::string(width - filled, ' ') << "] " << line << std::flush;
    } else if (finished == todo.size() || finished % 50 == 0) {
      out << "ingest: " << line << "\n";
    }
  };
  auto worker = [&] {
    for (size_t i = next++; i < todo.size(); i = next++) {
      const std::string& file = todo[i];
      absl::StatusOr<v1::SegmentResponse> response = absl::UnknownError("not read");
      if (auto bytes = ReadFile(file); !bytes.ok()) {
        response = bytes.status();
      } else {
        v1::SegmentRequest request;
        request.set_model(options.model);
        request.mutable_motion()->set_bvh(*std::move(bytes));
        request.mutable_motion()->set_name(file);
        response = segmenter.Segment(request);  // retried while UNAVAILABLE, up to reconnect_seconds
      }
      std::string line;
      if (response.ok()) {
        v1::IngestRecord record;
        record.set_file(file);
        record.set_model(response->model());
        record.set_version(response->version());
        record.set_num_frames(response->num_frames());
        *record.mutable_segments() = response->segments();
        google::protobuf::util::JsonPrintOptions print;
        print.preserve_proto_field_names = true;
        (void)google::protobuf::util::MessageToJsonString(record, &line, print);
      }
      std::lock_guard lock(mu);
      if (response.ok()) {
        sink << line << "\n";
        sink.flush();  // a killed run keeps every finished file
      } else {
        failures.push_back(absl::StrCat(file, ": ", response.status().message()));
      }
      ++finished;
      report();
    }
  };
  std::vector<std::thread> workers;
  for (int j = 0; j < std::min<int>(options.jobs, static_cast<int>(std::max<size_t>(todo.size(), 1))); ++j) {
    workers.emplace_back(worker);
  }
  for (std::thread& w : workers) w.join();
  if (options.progress_bar) out << "\n";
  if (todo.empty()) out << "ingest: nothing to do\n";
  if (!failures.empty()) {
    out << absl::StreamFormat("ingest: %d file(s) failed (rerun the same command to retry just these):\n", failures.size());
    for (const std::string& f : failures) out << "  " << f << "\n";
    return absl::DataLossError(absl::StrCat(failures.size(), " of ", todo.size(), " files could not be segmented"));
  }
  out << absl::StreamFormat("ingest: %d files segmented into %s\n", todo.size(), options.out_path);
  return absl::OkStatus();
}

}  // namespace dtfcn::cli

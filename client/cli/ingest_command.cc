#include "client/cli/ingest_command.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/cli/exit_code.h"
#include "client/cli/take_record.h"
#include "client/cli/take_sink.h"
#include "model/io/motion_file.h"
#include "model/util/status_macros.h"

namespace dtfcn::cli {
namespace {

namespace fs = std::filesystem;

// The output and the progress line, shared by the workers.
class IngestProgress {
 public:
  IngestProgress(TakeSink& sink, std::ostream& out, size_t total, bool progress_bar)
      : sink_(sink), out_(out), total_(total), progress_bar_(progress_bar), start_(Clock::now()) {}

  void Finished(const std::string& file, const absl::StatusOr<v1::TakeRecord>& record) {
    std::lock_guard lock(mu_);
    const absl::Status status = record.ok() ? sink_.Write(*record) : record.status();
    if (!status.ok()) {
      failures_.push_back(absl::StrCat(file, ": ", status.message()));
      unavailable_ = unavailable_ || absl::IsUnavailable(status);  // outputs are never UNAVAILABLE (take_sink.h)
    } else if (record->has_unknown_fraction()) {
      unlike_.emplace_back(record->unknown_fraction(), file);
    }
    ++finished_;
    Report();
  }
  // After the workers have ended.
  const std::vector<std::string>& failures() const { return failures_; }
  // The files of this run with the most frames unknown to the model, most first.
  std::vector<std::pair<double, std::string>> MostUnlike(size_t n) const {
    std::vector<std::pair<double, std::string>> sorted = unlike_;
    std::sort(sorted.begin(), sorted.end(), [](const auto& a, const auto& b) {
      return a.first != b.first ? a.first > b.first : a.second < b.second;
    });
    if (sorted.size() > n) sorted.resize(n);
    return sorted;
  }
  // Whether a file failed because the server was unavailable.
  bool unavailable() const { return unavailable_; }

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
  std::vector<std::pair<double, std::string>> unlike_;  // unknown fraction, file
  TakeSink& sink_;
  std::ostream& out_;
  const size_t total_;
  const bool progress_bar_;
  const Clock::time_point start_;
  std::vector<std::string> failures_;
  size_t finished_ = 0;
  bool unavailable_ = false;
};

}  // namespace

// Every motion file (.bvh, .c3d, .amc, any case) under `dir`, sorted.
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

absl::Status RunIngest(const std::string& dir, const IngestCommandOptions& options, std::ostream& out) {
  if (options.out_path.empty()) return UsageError("ingest needs --out FILE.jsonl (or FILE.sqlite)");
  if (options.jobs < 1) return UsageError("--jobs must be at least 1");
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return absl::NotFoundError(absl::StrCat(dir, " is not a folder"));
  const std::vector<std::string> files = ListTakes(dir);
  ASSIGN_OR_RETURN(std::unique_ptr<TakeSink> output, OpenTakeSink(options.out_path));
  if (const std::string repaired = output->repaired(); !repaired.empty()) out << "ingest: " << repaired << "\n";
  std::vector<std::string> todo;
  for (const std::string& f : files) {
    if (!output->done().contains(f)) todo.push_back(f);
  }
  out << absl::StreamFormat("ingest: %d motion files under %s, %d done by an earlier run, %d to segment with %d jobs\n",
                            files.size(), dir, files.size() - todo.size(), todo.size(), options.jobs);
  client::ConnectOptions connect = options.server;
  connect.retry_for = absl::Seconds(options.reconnect_seconds);
  ASSIGN_OR_RETURN(client::SegmenterClient segmenter, client::SegmenterClient::Create(connect));
  const TakeRequest request{
      .model = options.model, .skeleton_map = options.skeleton_map, .no_unknown = options.no_unknown, .asf = options.asf};

  IngestProgress progress(*output, out, todo.size(), options.progress_bar);
  std::atomic<size_t> next{0};
  std::vector<std::thread> workers;
  for (int j = 0; j < std::min<int>(options.jobs, static_cast<int>(std::max<size_t>(todo.size(), 1))); ++j) {
    workers.emplace_back([&] {
      for (size_t i = next++; i < todo.size(); i = next++) {
        progress.Finished(todo[i], SegmentTake(segmenter, request, todo[i]));
      }
    });
  }
  for (std::thread& w : workers) w.join();
  if (options.progress_bar) out << "\n";
  if (todo.empty()) out << "ingest: nothing to do\n";
  // Where the input has drifted from the training data, the files to look at first.
  if (const auto unlike = progress.MostUnlike(5); !unlike.empty() && unlike.front().first > 0) {
    out << "ingest: most unlike the model's training data (fraction of frames unknown):\n";
    for (const auto& [fraction, file] : unlike) {
      if (fraction > 0) out << absl::StreamFormat("  %5.1f%%  %s\n", 100 * fraction, file);
    }
  }
  if (const std::vector<std::string>& failures = progress.failures(); !failures.empty()) {
    out << absl::StreamFormat("ingest: %d file(s) failed (rerun the same command to retry just these):\n", failures.size());
    for (const std::string& f : failures) out << "  " << f << "\n";
    const std::string summary = absl::StrCat(failures.size(), " of ", todo.size(), " files could not be segmented");
    return progress.unavailable() ? absl::UnavailableError(absl::StrCat(summary, " (the server was unavailable)"))
                                  : absl::DataLossError(summary);
  }
  out << absl::StreamFormat("ingest: %d files segmented into %s\n", todo.size(), options.out_path);
  return absl::OkStatus();
}

}  // namespace dtfcn::cli

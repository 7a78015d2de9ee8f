#include "server/trainer/dataset_upload.h"

#include <algorithm>
#include <filesystem>
#include <map>
#include <random>
#include <set>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "model/io/dataset.h"
#include "model/util/file_util.h"
#include "model/util/status_macros.h"
#include "server/trainer/dataset_catalog.h"
#include "server/trainer/job_runner.h"

namespace dtfcn::server {
namespace {

namespace fs = std::filesystem;

constexpr char kStagingPrefix[] = ".upload-";

// Relative, inside the dataset folder, and spelled one way only: parts
// joined by single '/', none empty, '.' or '..', so that two spellings of
// one file cannot both be listed.
absl::Status CheckRelativePath(int index, const std::string& path) {
  bool bad = path.empty() || path.front() == '/' || path.back() == '/';
  for (absl::string_view part : absl::StrSplit(path, '/')) bad = bad || part.empty() || part == "." || part == "..";
  if (bad) {
    return absl::InvalidArgumentError(absl::StrCat("header.files[", index, "].path '", path,
                                                   "' must be a relative path inside the dataset, its parts joined "
                                                   "by single '/' (no '.', '..' or empty parts)"));
  }
  return absl::OkStatus();
}

// No listed path may also be a folder of another ("a" and "a/b").
absl::Status CheckFileFolderCollisions(const v1::UploadDatasetRequest::Header& header) {
  std::map<std::string, int> files;
  for (int i = 0; i < header.files_size(); ++i) files.emplace(header.files(i).path(), i);
  for (int i = 0; i < header.files_size(); ++i) {
    const std::string& path = header.files(i).path();
    for (size_t slash = path.find('/'); slash != std::string::npos; slash = path.find('/', slash + 1)) {
      if (auto it = files.find(path.substr(0, slash)); it != files.end()) {
        return absl::InvalidArgumentError(absl::StrCat("header.files[", it->second, "].path '", it->first,
                                                       "' is a file, but header.files[", i, "].path '", path,
                                                       "' needs it to be a folder"));
      }
    }
  }
  return absl::OkStatus();
}

absl::Status CreateParentFolders(const fs::path& path) {
  std::error_code ec;
  fs::create_directories(path.parent_path(), ec);
  if (ec) return absl::UnavailableError(absl::StrCat("cannot create ", path.parent_path().string(), ": ", ec.message()));
  return absl::OkStatus();
}

}  // namespace

int RemoveStaleUploads(const std::string& data_root) {
  int removed = 0;
  for (const std::string& name : SubfolderNames(data_root)) {
    std::error_code ec;
    if (name.starts_with(kStagingPrefix) && fs::remove_all(fs::path(data_root) / name, ec) > 0 && !ec) ++removed;
  }
  return removed;
}

absl::StatusOr<std::unique_ptr<DatasetUpload>> DatasetUpload::Start(const std::string& data_root,
                                                                    const v1::UploadDatasetRequest::Header& header,
                                                                    int64_t max_bytes) {
  RETURN_IF_ERROR(CheckFolderName("header.name", header.name()));
  if (header.files().empty()) return absl::InvalidArgumentError("header.files is empty");
  int64_t total = 0;
  bool has_manifest = false;
  std::set<std::string> seen;
  for (int i = 0; i < header.files_size(); ++i) {
    const v1::DatasetFile& f = header.files(i);
    RETURN_IF_ERROR(CheckRelativePath(i, f.path()));
    if (!seen.insert(f.path()).second) {
      return absl::InvalidArgumentError(absl::StrCat("header.files[", i, "].path '", f.path(), "' is listed twice"));
    }
    if (f.size_bytes() < 0) return absl::InvalidArgumentError(absl::StrCat("header.files[", i, "].size_bytes is negative"));
    const bool hex = f.sha256().size() == 64 &&
                     std::all_of(f.sha256().begin(), f.sha256().end(), [](char c) { return absl::ascii_isxdigit(c); });
    if (!hex) return absl::InvalidArgumentError(absl::StrCat("header.files[", i, "].sha256 is not 64 hex digits"));
    total += f.size_bytes();
    has_manifest = has_manifest || f.path() == kManifestFileName;
  }
  if (!has_manifest) return absl::InvalidArgumentError(absl::StrCat("header.files has no ", kManifestFileName));
  RETURN_IF_ERROR(CheckFileFolderCollisions(header));
  if (total > max_bytes) {
    return absl::ResourceExhaustedError(
        absl::StrCat("the upload has ", total, " bytes, over the trainer's limit of ", max_bytes));
  }
  std::error_code ec;
  if (fs::exists(fs::path(data_root) / header.name(), ec)) {
    return absl::AlreadyExistsError(absl::StrCat("a dataset named '", header.name(), "' exists already"));
  }
  std::unique_ptr<DatasetUpload> upload(new DatasetUpload);
  upload->data_root_ = data_root;
  upload->header_ = header;
  upload->received_.assign(header.files_size(), 0);
  upload->digests_.assign(header.files_size(), "");
  thread_local std::mt19937_64 rng(std::random_device{}());  // uploads start on several threads
  upload->staging_ = (fs::path(data_root) / absl::StrFormat("%s%s-%016x", kStagingPrefix, header.name(), rng())).string();
  fs::create_directories(upload->staging_, ec);
  if (ec) return absl::UnavailableError(absl::StrCat("cannot create ", upload->staging_, ": ", ec.message()));
  return upload;
}

DatasetUpload::~DatasetUpload() {
  out_.close();
  if (!committed_ && !staging_.empty()) {
    std::error_code ec;
    fs::remove_all(staging_, ec);
  }
}

absl::Status DatasetUpload::CloseCurrent() {
  if (current_ < 0) return absl::OkStatus();
  out_.close();
  const std::string& path = header_.files(current_).path();
  if (!out_) return absl::UnavailableError(absl::StrCat("cannot write ", path, " (is the disk full?)"));
  // Durable before the dataset can become visible under its name.
  RETURN_IF_ERROR(SyncFile((fs::path(staging_) / path).string()));
  digests_[current_] = hash_->HexDigest();
  current_ = -1;
  return absl::OkStatus();
}

absl::Status DatasetUpload::Append(const v1::UploadDatasetRequest::Chunk& chunk) {
  const int i = chunk.file();
  if (i < 0 || i >= header_.files_size()) {
    return absl::InvalidArgumentError(absl::StrCat("chunk.file ", i, " is not an index into header.files"));
  }
  if (i != current_) {
    if (!digests_[i].empty() || received_[i] > 0) {
      return absl::InvalidArgumentError(absl::StrCat("chunks of '", header_.files(i).path(),
                                                     "' must arrive together, in order"));
    }
    RETURN_IF_ERROR(CloseCurrent());
    const fs::path path = fs::path(staging_) / header_.files(i).path();
    RETURN_IF_ERROR(CreateParentFolders(path));
    out_.open(path, std::ios::binary | std::ios::trunc);
    if (!out_) return absl::UnavailableError(absl::StrCat("cannot create ", header_.files(i).path()));
    hash_ = std::make_unique<Sha256>();
    current_ = i;
  }
  received_[i] += static_cast<int64_t>(chunk.data().size());
  if (received_[i] > header_.files(i).size_bytes()) {
    return absl::DataLossError(absl::StrCat("'", header_.files(i).path(), "' is longer than the ",
                                            header_.files(i).size_bytes(), " bytes its header says"));
  }
  hash_->Update(chunk.data());
  out_.write(chunk.data().data(), static_cast<std::streamsize>(chunk.data().size()));
  if (!out_) return absl::UnavailableError(absl::StrCat("cannot write ", header_.files(i).path(), " (is the disk full?)"));
  return absl::OkStatus();
}

absl::StatusOr<v1::Dataset> DatasetUpload::Commit() {
  RETURN_IF_ERROR(CloseCurrent());
  for (int i = 0; i < header_.files_size(); ++i) {
    const v1::DatasetFile& f = header_.files(i);
    if (received_[i] != f.size_bytes()) {
      return absl::DataLossError(
          absl::StrCat("'", f.path(), "' arrived with ", received_[i], " of its ", f.size_bytes(), " bytes"));
    }
    if (digests_[i].empty()) digests_[i] = Sha256Hex("");  // an empty file sends no chunk
    if (absl::AsciiStrToLower(f.sha256()) != digests_[i]) {
      return absl::DataLossError(absl::StrCat("'", f.path(), "' has sha256 ", digests_[i], ", not ", f.sha256(),
                                              " as its header says"));
    }
    if (received_[i] == 0) {
      const fs::path path = fs::path(staging_) / f.path();
      RETURN_IF_ERROR(CreateParentFolders(path));
      std::ofstream empty(path, std::ios::binary);
      if (!empty) return absl::UnavailableError(absl::StrCat("cannot create ", f.path()));
    }
  }
  // As training will load it: every listed file present and parsing.
  ASSIGN_OR_RETURN(const Dataset dataset, LoadDataset(staging_));
  // The trainer reads this instead of the takes from now on (dataset_catalog.h).
  const v1::Dataset summary = DatasetSummary(header_.name(), dataset);
  RETURN_IF_ERROR(WriteDatasetSummary(staging_, summary));
  std::set<std::string> folders = {staging_};  // every folder's entries durable too
  for (const v1::DatasetFile& f : header_.files()) folders.insert((fs::path(staging_) / f.path()).parent_path().string());
  for (const std::string& folder : folders) RETURN_IF_ERROR(SyncDirectory(folder));
  const fs::path target = fs::path(data_root_) / header_.name();
  std::error_code ec;
  if (fs::exists(target, ec)) return absl::AlreadyExistsError(absl::StrCat("a dataset named '", header_.name(), "' exists already"));
  fs::rename(staging_, target, ec);
  if (ec) return absl::UnavailableError(absl::StrCat("cannot move the upload into place: ", ec.message()));
  committed_ = true;
  RETURN_IF_ERROR(SyncDirectory(data_root_));
  return summary;
}

}  // namespace dtfcn::server

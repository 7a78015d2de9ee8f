#include "model/util/file_util.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "absl/strings/str_cat.h"
#include "model/util/crash_point.h"

namespace dtfcn {
namespace {

absl::Status ErrnoStatus(absl::string_view what, const std::string& path) {
  int err = errno;
  std::string message = absl::StrCat(what, " ", path, ": ", std::strerror(err));
  if (err == ENOENT) return absl::NotFoundError(message);
  if (err == ENOSPC || err == EDQUOT) return absl::ResourceExhaustedError(message);
  if (err == EACCES || err == EPERM) return absl::PermissionDeniedError(message);
  return absl::InternalError(message);
}

absl::Status WriteAll(int fd, const std::string& path, absl::string_view data) {
  const char* p = data.data();
  size_t left = data.size();
  while (left > 0) {
    const ssize_t n = ::write(fd, p, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      return ErrnoStatus("cannot write", path);
    }
    p += n;
    left -= static_cast<size_t>(n);
  }
  return absl::OkStatus();
}

// close() can report the error of a delayed write (NFS, a full disk).
absl::Status CloseChecked(int fd, const std::string& path) {
  if (::close(fd) != 0 && errno != EINTR) return ErrnoStatus("cannot close", path);
  return absl::OkStatus();
}

// Unique per call, so two threads of one process never share a temporary file.
std::string TemporarySibling(const std::string& path) {
  static std::atomic<uint64_t> counter{0};
  return absl::StrCat(path, ".tmp.", ::getpid(), ".", counter.fetch_add(1, std::memory_order_relaxed));
}

// fsync of `path` opened with `flags`; `kind` names it in errors ("directory ").
absl::Status SyncPath(const std::string& path, int flags, const char* kind) {
  const std::string name = kind + path;  // before any call that may change errno
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | flags);
  if (fd < 0) return ErrnoStatus("cannot open", name);
  if (::fsync(fd) != 0) {
    absl::Status s = ErrnoStatus("cannot fsync", name);
    ::close(fd);
    return s;
  }
  return CloseChecked(fd, path);
}

}  // namespace

absl::StatusOr<std::string> ReadFile(const std::string& path, int64_t max_bytes) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    if (!std::filesystem::exists(path, ec)) {
      return absl::NotFoundError(absl::StrCat("no such file: ", path));
    }
    return absl::InvalidArgumentError(absl::StrCat("not a regular file: ", path));
  }
  auto size = std::filesystem::file_size(path, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot stat ", path, ": ", ec.message()));
  if (static_cast<int64_t>(size) > max_bytes) {
    return absl::ResourceExhaustedError(
        absl::StrCat(path, " is ", size, " bytes, over the limit of ", max_bytes));
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) return ErrnoStatus("cannot open", path);
  std::string data(size, '\0');
  in.read(data.data(), static_cast<std::streamsize>(size));
  if (in.gcount() != static_cast<std::streamsize>(size)) {
    return absl::DataLossError(absl::StrCat("short read of ", path));
  }
  return data;
}

absl::Status WriteFileAtomically(const std::string& path, absl::string_view contents) {
  const std::string tmp = TemporarySibling(path);
  int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return ErrnoStatus("cannot create", tmp);
  // In two halves, so that the crash tests can die between them.
  const size_t half = contents.size() / 2;
  absl::Status written = WriteAll(fd, tmp, contents.substr(0, half));
  if (written.ok()) {
    CrashPoint("write_file.partial");
    written = WriteAll(fd, tmp, contents.substr(half));
  }
  if (!written.ok()) {
    ::close(fd);
    ::unlink(tmp.c_str());
    return written;
  }
  if (::fsync(fd) != 0) {
    absl::Status s = ErrnoStatus("cannot fsync", tmp);
    ::close(fd);
    ::unlink(tmp.c_str());
    return s;
  }
  if (absl::Status s = CloseChecked(fd, tmp); !s.ok()) {
    ::unlink(tmp.c_str());
    return s;
  }
  CrashPoint("write_file.before_rename");
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    absl::Status s = ErrnoStatus("cannot rename to", path);
    ::unlink(tmp.c_str());
    return s;
  }
  std::string dir = std::filesystem::path(path).parent_path().string();
  return SyncDirectory(dir.empty() ? "." : dir);
}

std::vector<std::string> SubfolderNames(const std::string& dir) {
  std::vector<std::string> names;
  std::error_code ec;
  for (std::filesystem::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    std::error_code type_error;
    if (it->is_directory(type_error)) names.push_back(it->path().filename().string());
  }
  std::sort(names.begin(), names.end());
  return names;
}

absl::Status SyncDirectory(const std::string& path) { return SyncPath(path, O_DIRECTORY, "directory "); }

absl::Status SyncFile(const std::string& path) { return SyncPath(path, 0, ""); }

}  // namespace dtfcn

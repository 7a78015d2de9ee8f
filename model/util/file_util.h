// Whole-file reads and atomic whole-file writes, returning absl::Status.
#ifndef DTFCN_MODEL_UTIL_FILE_UTIL_H_
#define DTFCN_MODEL_UTIL_FILE_UTIL_H_

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "absl/strings/string_view.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace dtfcn {

// Reads a whole file. NOT_FOUND if it does not exist; RESOURCE_EXHAUSTED if
// it is larger than max_bytes.
absl::StatusOr<std::string> ReadFile(const std::string& path,
                                     int64_t max_bytes = int64_t{1} << 32);

// Writes `contents` to a temporary sibling (a name unique to this call),
// fsyncs and closes it (both checked) and renames it over `path`, so readers
// see the old or the new file, never a torn one.
absl::Status WriteFileAtomically(const std::string& path, absl::string_view contents);

// Names of the folders directly inside `dir`, sorted; empty if `dir` cannot
// be read. Never throws: an entry that vanishes while it is listed (a
// version being removed) is skipped.
std::vector<std::string> SubfolderNames(const std::string& dir);

// fsync of a directory, so that a rename inside it is durable.
absl::Status SyncDirectory(const std::string& path);

// fsync of a file written by other means (a stream), before it becomes visible.
absl::Status SyncFile(const std::string& path);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_UTIL_FILE_UTIL_H_

// The one place where absl::Status becomes grpc::Status (same codes, same message).
#ifndef DTFCN_SERVER_COMMON_STATUS_UTIL_H_
#define DTFCN_SERVER_COMMON_STATUS_UTIL_H_

#include <string>

#include "absl/functional/function_ref.h"
#include "absl/status/status.h"
#include "absl/strings/string_view.h"
#include "grpcpp/support/status.h"

namespace dtfcn::server {

grpc::Status ToGrpcStatus(const absl::Status& status);
// Canonical upper-case name of a gRPC code ("INVALID_ARGUMENT"), for metric labels.
std::string CodeName(grpc::StatusCode code);

// Runs `body`. An exception it lets out (std::bad_alloc building a large
// response, say) becomes INTERNAL naming `where`, for this call only, and
// sets *threw (if given); the thread and every other call go on.
absl::Status StatusOfCall(absl::string_view where, absl::FunctionRef<absl::Status()> body, bool* threw = nullptr);

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_COMMON_STATUS_UTIL_H_

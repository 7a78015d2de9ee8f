// The one place where absl::Status becomes grpc::Status (same codes, same message).
#ifndef DTFCN_SERVER_COMMON_STATUS_UTIL_H_
#define DTFCN_SERVER_COMMON_STATUS_UTIL_H_

#include <string>

#include "absl/status/status.h"
#include "grpcpp/support/status.h"

namespace dtfcn::server {

grpc::Status ToGrpcStatus(const absl::Status& status);
// Canonical upper-case name of a gRPC code ("INVALID_ARGUMENT"), for metric labels.
std::string CodeName(grpc::StatusCode code);

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_COMMON_STATUS_UTIL_H_

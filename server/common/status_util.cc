#include "server/common/status_util.h"

#include <iterator>
#include <new>

#include "absl/strings/str_cat.h"

namespace dtfcn::server {

grpc::Status ToGrpcStatus(const absl::Status& status) {
  if (status.ok()) return grpc::Status::OK;
  // absl and gRPC share the canonical code numbering.
  return grpc::Status(static_cast<grpc::StatusCode>(status.code()), std::string(status.message()));
}

std::string CodeName(grpc::StatusCode code) {
  static const char* const kNames[] = {"OK",
                                       "CANCELLED",
                                       "UNKNOWN",
                                       "INVALID_ARGUMENT",
                                       "DEADLINE_EXCEEDED",
                                       "NOT_FOUND",
                                       "ALREADY_EXISTS",
                                       "PERMISSION_DENIED",
                                       "RESOURCE_EXHAUSTED",
                                       "FAILED_PRECONDITION",
                                       "ABORTED",
                                       "OUT_OF_RANGE",
                                       "UNIMPLEMENTED",
                                       "INTERNAL",
                                       "UNAVAILABLE",
                                       "DATA_LOSS",
                                       "UNAUTHENTICATED"};
  const int i = static_cast<int>(code);
  return i >= 0 && i < static_cast<int>(std::size(kNames)) ? kNames[i] : "UNKNOWN";
}

absl::Status StatusOfCall(absl::string_view where, absl::FunctionRef<absl::Status()> body, bool* threw) {
  bool ignored = false;
  if (threw == nullptr) threw = &ignored;
  *threw = true;
  try {
    absl::Status status = body();
    *threw = false;
    return status;
  } catch (const std::bad_alloc&) {
    return absl::InternalError(absl::StrCat(where, ": out of memory"));
  } catch (const std::exception& e) {
    return absl::InternalError(absl::StrCat(where, " failed: ", e.what()));
  } catch (...) {
    return absl::InternalError(absl::StrCat(where, " failed: an exception of unknown type"));
  }
}

}  // namespace dtfcn::server

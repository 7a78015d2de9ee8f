// RETURN_IF_ERROR / ASSIGN_OR_RETURN for absl::Status code (Abseil 20220623
// ships neither). The one place these are defined.
#ifndef DTFCN_MODEL_UTIL_STATUS_MACROS_H_
#define DTFCN_MODEL_UTIL_STATUS_MACROS_H_

#include "absl/status/status.h"
#include "absl/status/statusor.h"

#define DTFCN_CONCAT_INNER_(a, b) a##b
#define DTFCN_CONCAT_(a, b) DTFCN_CONCAT_INNER_(a, b)

// Returns the status of `expr` from the enclosing function if it is not OK.
#define RETURN_IF_ERROR(expr)                          \
  do {                                                 \
    if (absl::Status dtfcn_status_ = (expr);           \
        !dtfcn_status_.ok()) {                         \
      return dtfcn_status_;                            \
    }                                                  \
  } while (false)

// ASSIGN_OR_RETURN(lhs, expr): evaluates the StatusOr `expr`; on error returns
// its status, otherwise moves the value into `lhs` (which may declare a variable).
#define ASSIGN_OR_RETURN(lhs, expr) \
  DTFCN_ASSIGN_OR_RETURN_IMPL_(DTFCN_CONCAT_(dtfcn_statusor_, __LINE__), lhs, expr)

#define DTFCN_ASSIGN_OR_RETURN_IMPL_(statusor, lhs, expr) \
  auto statusor = (expr);                                 \
  if (!statusor.ok()) return std::move(statusor).status(); \
  lhs = *std::move(statusor)

#endif  // DTFCN_MODEL_UTIL_STATUS_MACROS_H_

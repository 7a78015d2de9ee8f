// EXPECT_OK / ASSERT_OK for absl::Status and StatusOr (Abseil 20220623 has no
// status matchers). The one place these are defined.
#ifndef DTFCN_TESTS_UNIT_STATUS_TESTING_H_
#define DTFCN_TESTS_UNIT_STATUS_TESTING_H_

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "gtest/gtest.h"

namespace dtfcn::testing {

inline const absl::Status& ToStatus(const absl::Status& s) { return s; }
template <typename T>
const absl::Status& ToStatus(const absl::StatusOr<T>& s) {
  return s.status();
}

}  // namespace dtfcn::testing

#define EXPECT_OK(expr) EXPECT_TRUE(::dtfcn::testing::ToStatus(expr).ok()) << ::dtfcn::testing::ToStatus(expr)
#define ASSERT_OK(expr) ASSERT_TRUE(::dtfcn::testing::ToStatus(expr).ok()) << ::dtfcn::testing::ToStatus(expr)

// ASSERT_OK_AND_ASSIGN(const T x, StatusOrExpression): asserts success, then declares x from the value.
#define DTFCN_STATUS_TESTING_CONCAT_INNER(a, b) a##b
#define DTFCN_STATUS_TESTING_CONCAT(a, b) DTFCN_STATUS_TESTING_CONCAT_INNER(a, b)
#define ASSERT_OK_AND_ASSIGN(lhs, expr) \
  ASSERT_OK_AND_ASSIGN_IMPL(DTFCN_STATUS_TESTING_CONCAT(status_or_, __LINE__), lhs, expr)
#define ASSERT_OK_AND_ASSIGN_IMPL(var, lhs, expr)   \
  auto var = (expr);                                \
  ASSERT_TRUE(var.ok()) << var.status();            \
  lhs = *std::move(var)

// Where Debian's assimp-testmodels puts the CMU BVH recordings.
#define DTFCN_CMU_BVH(name) (std::string(DTFCN_TEST_BVH_DIR) + "/" + (name))

#endif  // DTFCN_TESTS_UNIT_STATUS_TESTING_H_

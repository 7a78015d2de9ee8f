// A fresh folder for the running test, so that tests never see each other's files.
#ifndef DTFCN_TESTS_UNIT_TEST_DIR_H_
#define DTFCN_TESTS_UNIT_TEST_DIR_H_

#include <filesystem>
#include <string>

#include "gtest/gtest.h"

namespace dtfcn::testing {

// <TempDir>/<prefix>_<test name>, emptied and created.
inline std::filesystem::path FreshTestDir(const std::string& prefix) {
  const std::filesystem::path dir = std::filesystem::path(::testing::TempDir()) /
                                    (prefix + "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

}  // namespace dtfcn::testing

#endif  // DTFCN_TESTS_UNIT_TEST_DIR_H_

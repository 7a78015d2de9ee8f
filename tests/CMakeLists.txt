# The test programs' own code is not what they measure: in the sanitized CI
# tree it compiles at -O1 (after the build type's -O3, so it wins), which
# keeps ASan's reports exact and spends less of the two-core build on
# optimising gtest and gRPC templates. The libraries and services they test
# keep -O3. Benchmarks keep -O3 everywhere.
if(DTFCN_SANITIZE)
  set(DTFCN_TEST_COMPILE_OPTIONS -O1)
endif()

add_subdirectory(unit)
add_subdirectory(load)
add_subdirectory(bench)
add_subdirectory(integration)
add_subdirectory(faults)

# The lock annotations of the services, checked by clang (GCC ignores them).
add_test(NAME thread_safety_check
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/sanitizers/thread_safety.sh ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR})
set_tests_properties(thread_safety_check PROPERTIES LABELS static TIMEOUT 600)

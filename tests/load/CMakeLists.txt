# Load programs against a real dtfcn-server: the live-session client they
# share, and the soak test (a short run is a ctest; the 10-minute acceptance
# run is a documented command, see tests/README.md).
add_library(dtfcn_load live_load.cc echo_service.cc)
target_include_directories(dtfcn_load PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(dtfcn_load PUBLIC dtfcn_proto_grpc dtfcn_io)
# main() of the programs here and in tests/bench: flags, then dtfcn::ProgramMain().
add_library(dtfcn_flags_main flags_main.cc)
target_link_libraries(dtfcn_flags_main PUBLIC absl::flags_parse)

find_package(Torch REQUIRED CONFIG)
add_executable(soak soak.cc)
target_compile_options(soak PRIVATE ${DTFCN_TEST_COMPILE_OPTIONS})
target_link_libraries(soak PRIVATE dtfcn_load dtfcn_server_common dtfcn_package dtfcn_test_models dtfcn_server_process absl::flags
                                   dtfcn_flags_main ${TORCH_LIBRARIES})
target_compile_definitions(soak PRIVATE DTFCN_TEST_BVH_DIR="${DTFCN_TEST_BVH_DIR}"
                                        DTFCN_SERVER_BINARY="$<TARGET_FILE:dtfcn-server>")
add_dependencies(soak dtfcn-server)
add_test(NAME soak_smoke
         COMMAND soak --sessions 40 --seconds 20 --reload_seconds 2 --segment_per_second 5 --channels 32
                      --max_rss_growth_percent 0 --deadlock_detection)
set_tests_properties(soak_smoke PROPERTIES LABELS load TIMEOUT 300)

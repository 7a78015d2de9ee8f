# Google Benchmark programs. Each also runs once, very briefly, as a ctest
# (label "bench-smoke") so that they keep working; real figures come from
# running them by hand (see tests/README.md).
#   dtfcn_bench(NAME LIBS lib... [SMOKE_ARGS arg...])
function(dtfcn_bench name)
  cmake_parse_arguments(PARSE_ARGV 1 bench "" "" "LIBS;SMOKE_ARGS")
  add_executable(${name} ${name}.cc)
  target_link_libraries(${name} PRIVATE ${bench_LIBS} benchmark::benchmark)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE DTFCN_TEST_BVH_DIR="${DTFCN_TEST_BVH_DIR}"
                                             DTFCN_TEST_C3D_DIR="${DTFCN_TEST_C3D_DIR}"
                                             DTFCN_TEST_CMU_DIR="${DTFCN_TEST_CMU_DIR}")
  add_test(NAME ${name}_smoke COMMAND ${name} --benchmark_min_time=0.01 ${bench_SMOKE_ARGS})
  set_tests_properties(${name}_smoke PROPERTIES LABELS bench-smoke TIMEOUT 300)
endfunction()

dtfcn_bench(io_bench LIBS dtfcn_synth dtfcn_encode)

find_package(Torch REQUIRED CONFIG)
dtfcn_bench(nets_bench LIBS dtfcn_nets ${TORCH_LIBRARIES})
# The smoke run keeps to 1 and 64 sessions (and the spread flush of 64): 1024 sessions warming up under
# the sanitizers took two minutes of CI to show nothing the smaller batch does not.
dtfcn_bench(stream_bench LIBS dtfcn_stream ${TORCH_LIBRARIES}
            SMOKE_ARGS "--benchmark_filter=BM_IncrementalStep/sessions:(1|64)/|BM_EndOfStreamFlush/sessions:64/bounded:1|BM_WindowRecompute")
dtfcn_torch_pch(nets_bench)
dtfcn_torch_pch(stream_bench)

# Programs that drive a real dtfcn-server (commands, not Google Benchmark):
# serving overhead of Segment, and concurrent live sessions.
function(dtfcn_server_bench name)
  add_executable(${name} ${name}.cc)
  target_link_libraries(${name} PRIVATE dtfcn_package dtfcn_io dtfcn_test_models dtfcn_proto_grpc dtfcn_server_common
                                        dtfcn_server_process absl::flags dtfcn_flags_main ${TORCH_LIBRARIES})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE DTFCN_TEST_BVH_DIR="${DTFCN_TEST_BVH_DIR}"
                                             DTFCN_SERVER_BINARY="$<TARGET_FILE:dtfcn-server>")
  add_dependencies(${name} dtfcn-server)
  add_test(NAME ${name}_smoke COMMAND ${name} ${ARGN})
  set_tests_properties(${name}_smoke PROPERTIES LABELS bench-smoke TIMEOUT 300)
endfunction()

dtfcn_server_bench(segment_bench --requests 3 --ingest_takes 2)
target_compile_definitions(segment_bench PRIVATE DTFCN_CLI_BINARY="$<TARGET_FILE:dtfcn>")
target_link_libraries(segment_bench PRIVATE dtfcn_load)
add_dependencies(segment_bench dtfcn)
dtfcn_server_bench(stream_load_bench --sessions 4 --seconds 1 --engine_sessions 4 --latency_sessions 2)
target_link_libraries(stream_load_bench PRIVATE dtfcn_load dtfcn_stream)
# Captures of several performers, one frame per message.
add_test(NAME stream_load_bench_performers_smoke
         COMMAND stream_load_bench --performers 4 --sessions 8 --chunk_frames 1 --seconds 1 --engine_sessions 4
                 --latency_sessions 0)
set_tests_properties(stream_load_bench_performers_smoke PROPERTIES LABELS bench-smoke TIMEOUT 300)

# Service overhead of dtfcn-trainer against an in-process cross-validation.
add_executable(trainer_bench trainer_bench.cc)
target_link_libraries(trainer_bench PRIVATE dtfcn_evaluation dtfcn_io dtfcn_proto_grpc dtfcn_server_process absl::flags
                                            dtfcn_flags_main)
target_include_directories(trainer_bench PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(trainer_bench PRIVATE DTFCN_TRAINER_BINARY="$<TARGET_FILE:dtfcn-trainer>")
add_dependencies(trainer_bench dtfcn-trainer)
add_test(NAME trainer_bench_smoke
         COMMAND bash -c "rm -rf \"$0\" && $<TARGET_FILE:dtfcn> synth --out \"$0/small\" --sequences 4 --seed 2 --min_frames 200 --max_frames 260 >/dev/null && $<TARGET_FILE:trainer_bench> --data_root \"$0\" --dataset small --folds 2 --epochs 1 && $<TARGET_FILE:trainer_bench> --data_root \"$0\" --dataset small --list_datasets 3"
                 ${CMAKE_CURRENT_BINARY_DIR}/trainer_bench_smoke)
set_tests_properties(trainer_bench_smoke PROPERTIES LABELS bench-smoke TIMEOUT 300)

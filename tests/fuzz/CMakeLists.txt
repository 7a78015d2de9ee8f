# libFuzzer targets; configured only with -DDTFCN_FUZZ=ON and clang (see tests/fuzz/run.sh).
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "DTFCN_FUZZ needs clang (CMAKE_CXX_COMPILER=clang++)")
endif()

add_executable(bvh_fuzzer bvh_fuzzer.cc)
target_link_libraries(bvh_fuzzer PRIVATE dtfcn_io)
target_link_options(bvh_fuzzer PRIVATE -fsanitize=fuzzer)

add_executable(labels_fuzzer labels_fuzzer.cc)
target_link_libraries(labels_fuzzer PRIVATE dtfcn_io)
target_link_options(labels_fuzzer PRIVATE -fsanitize=fuzzer)

add_executable(manifest_fuzzer manifest_fuzzer.cc)
target_link_libraries(manifest_fuzzer PRIVATE dtfcn_io)
target_link_options(manifest_fuzzer PRIVATE -fsanitize=fuzzer)

add_executable(request_fuzzer request_fuzzer.cc)
target_link_libraries(request_fuzzer PRIVATE dtfcn_io)
target_link_options(request_fuzzer PRIVATE -fsanitize=fuzzer)

add_executable(stream_fuzzer stream_fuzzer.cc)
target_link_libraries(stream_fuzzer PRIVATE dtfcn_stream_input)
target_link_options(stream_fuzzer PRIVATE -fsanitize=fuzzer)

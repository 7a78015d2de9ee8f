# libFuzzer targets; configured only with -DDTFCN_FUZZ=ON and clang (see tests/fuzz/run.sh).
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "DTFCN_FUZZ needs clang (CMAKE_CXX_COMPILER=clang++)")
endif()

# dtfcn_fuzzer(NAME LIBS...): NAME_fuzzer from NAME_fuzzer.cc.
function(dtfcn_fuzzer name)
  add_executable(${name}_fuzzer ${name}_fuzzer.cc)
  target_link_libraries(${name}_fuzzer PRIVATE ${ARGN})
  target_link_options(${name}_fuzzer PRIVATE -fsanitize=fuzzer)
endfunction()

dtfcn_fuzzer(bvh dtfcn_io)
dtfcn_fuzzer(asf_amc dtfcn_encode)
dtfcn_fuzzer(c3d dtfcn_io)
dtfcn_fuzzer(labels dtfcn_io)
dtfcn_fuzzer(manifest dtfcn_io)
dtfcn_fuzzer(request dtfcn_io dtfcn_encode)
dtfcn_fuzzer(stream dtfcn_stream_input)

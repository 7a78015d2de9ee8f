# Examples of the client library, built with everything so that they cannot rot;
# tests/integration/cli_services_test.sh runs this one against a real server.
add_executable(segment_and_stream segment_and_stream.cc)
target_link_libraries(segment_and_stream PRIVATE dtfcn_client dtfcn_io)

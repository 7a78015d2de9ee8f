# Client library over the generated stubs (channels, deadlines, retries).
add_library(dtfcn_client client.cc resumable_session.cc)
target_include_directories(dtfcn_client PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(dtfcn_client PUBLIC dtfcn_proto_grpc dtfcn_util absl::status absl::statusor absl::time absl::strings)

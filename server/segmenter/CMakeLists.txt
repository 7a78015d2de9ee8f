# dtfcn-server: the Segmenter service over the model repository.
# Pieces without gRPC or LibTorch (unit tests and the fuzz build use them alone).
add_library(dtfcn_session_slots session_slots.cc)
target_include_directories(dtfcn_session_slots PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(dtfcn_session_slots PUBLIC absl::status absl::strings absl::synchronization absl::flat_hash_map)
add_library(dtfcn_stream_input stream_input.cc capture_input.cc)
target_include_directories(dtfcn_stream_input PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(dtfcn_stream_input PUBLIC dtfcn_encode dtfcn_proto absl::status absl::statusor absl::strings)
if(DTFCN_FUZZ)
  return()
endif()

add_library(dtfcn_stream_admission stream_admission.cc)
target_include_directories(dtfcn_stream_admission PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(dtfcn_stream_admission PUBLIC absl::status absl::str_format absl::time)

add_library(dtfcn_segmenter segmenter_service.cc stream_reactor.cc stream_scheduler.cc)
target_link_libraries(dtfcn_segmenter PUBLIC dtfcn_session_slots dtfcn_stream_input dtfcn_stream_admission dtfcn_server_common dtfcn_repository dtfcn_io dtfcn_proto_grpc
                                       absl::flat_hash_map)

add_executable(dtfcn-server server_main.cc)
target_link_libraries(dtfcn-server PRIVATE dtfcn_segmenter dtfcn_nets gRPC::grpc++_reflection
                                           absl::flags absl::flags_parse absl::flags_usage)
install(TARGETS dtfcn-server RUNTIME DESTINATION bin)

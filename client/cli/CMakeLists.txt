# No LibTorch here: the tool is the wire plus file formats (tests/CMakeLists.txt checks with ldd).
add_library(dtfcn_cli_commands data_commands.cc exit_code.cc ingest_command.cc moved_commands.cc proto_json.cc
                               render_command.cc schema_command.cc segment_command.cc service_commands.cc
                               stream_command.cc capture_take.cc take_record.cc take_sink.cc)
target_link_libraries(dtfcn_cli_commands PUBLIC dtfcn_client dtfcn_train_flags dtfcn_io dtfcn_synth dtfcn_encode dtfcn_eval
                                                dtfcn_sqlite dtfcn_proto_grpc absl::status absl::strings absl::str_format
                                                absl::flags_reflection)

find_package(PkgConfig REQUIRED)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)
target_link_libraries(dtfcn_cli_commands PRIVATE PkgConfig::CAIRO)

add_executable(dtfcn main.cc)
target_link_libraries(dtfcn PRIVATE dtfcn_cli_commands absl::flags absl::flags_parse absl::flags_reflection absl::flags_usage
                                    absl::flags_usage_internal)

install(TARGETS dtfcn RUNTIME DESTINATION bin)

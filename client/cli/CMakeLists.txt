# No LibTorch here: the tool is the wire plus file formats (tests/CMakeLists.txt checks with ldd).
add_library(dtfcn_cli_commands data_commands.cc exit_code.cc ingest_command.cc moved_commands.cc proto_json.cc
                               render_command.cc schema_command.cc segment_command.cc service_commands.cc
                               stream_command.cc capture_take.cc take_record.cc take_sink.cc view_command.cc
                               ${CMAKE_CURRENT_BINARY_DIR}/view_take_page.cc ${CMAKE_CURRENT_BINARY_DIR}/view_index_page.cc)

# dtfcn view's page templates, carried in the binary (view/embed.cmake).
function(embed_page page symbol)
  add_custom_command(OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/view_${page}_page.cc
                     COMMAND ${CMAKE_COMMAND} -DIN=${CMAKE_CURRENT_SOURCE_DIR}/view/${page}.html
                             -DOUT=${CMAKE_CURRENT_BINARY_DIR}/view_${page}_page.cc -DNAME=${symbol}
                             -P ${CMAKE_CURRENT_SOURCE_DIR}/view/embed.cmake
                     DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/view/${page}.html ${CMAKE_CURRENT_SOURCE_DIR}/view/embed.cmake
                     COMMENT "Embedding view/${page}.html")
endfunction()
embed_page(take kTakePage)
embed_page(index kIndexPage)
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

# dtfcn-trainer: cross-validation jobs over gRPC, publishing into the model repository.
# The job store alone (SQLite + messages), so that its test links no LibTorch.
add_library(dtfcn_job_store job_store.cc)
target_include_directories(dtfcn_job_store PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(dtfcn_job_store PUBLIC dtfcn_proto dtfcn_sqlite absl::status absl::statusor
                                             absl::synchronization absl::time)

add_library(dtfcn_trainer dataset_catalog.cc dataset_upload.cc job_runner.cc job_manager.cc job_folder.cc local_commands.cc
                          trainer_service.cc)
target_link_libraries(dtfcn_trainer PUBLIC dtfcn_job_store dtfcn_server_common dtfcn_evaluation dtfcn_train_flags
                                           dtfcn_package dtfcn_io dtfcn_proto_grpc absl::flags absl::synchronization
                                           absl::time)

add_executable(dtfcn-trainer trainer_main.cc)
target_link_libraries(dtfcn-trainer PRIVATE dtfcn_trainer gRPC::grpc++_reflection absl::flags absl::flags_parse
                                            absl::flags_usage)
install(TARGETS dtfcn-trainer RUNTIME DESTINATION bin)

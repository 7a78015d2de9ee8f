# Shared by both services: --help, status mapping, metrics, the work pool, stop signals, TLS credentials.
find_package(prometheus-cpp CONFIG REQUIRED)
add_library(dtfcn_server_common help.cc metrics.cc status_util.cc stop_signal.cc tls_credentials.cc tls_flags.cc work_pool.cc)
target_include_directories(dtfcn_server_common PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(dtfcn_server_common PUBLIC gRPC::grpc++ prometheus-cpp::core dtfcn_util dtfcn_version absl::status absl::statusor
                                                 absl::flags absl::flags_reflection absl::synchronization absl::strings absl::time)

# Generated code of the wire contract, as two targets: the messages (used by
# model/ for the model card and manifests) and the gRPC services (server, client).
set(DTFCN_PROTO_FILES
  dtfcn/v1/motion.proto
  dtfcn/v1/model.proto
  dtfcn/v1/segmenter.proto
  dtfcn/v1/trainer.proto
  dtfcn/v1/records.proto
  # The standard health-checking contract, for clients (the servers use gRPC's built-in service).
  grpc/health/v1/health.proto
)

set(gen_dir "${CMAKE_CURRENT_BINARY_DIR}/gen")
file(MAKE_DIRECTORY "${gen_dir}")
find_program(GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)

set(msg_srcs)
set(grpc_srcs)
foreach(proto ${DTFCN_PROTO_FILES})
  string(REGEX REPLACE "\\.proto$" "" stem "${proto}")
  set(pb_cc "${gen_dir}/${stem}.pb.cc")
  set(pb_h "${gen_dir}/${stem}.pb.h")
  set(grpc_cc "${gen_dir}/${stem}.grpc.pb.cc")
  set(grpc_h "${gen_dir}/${stem}.grpc.pb.h")
  add_custom_command(
    OUTPUT "${pb_cc}" "${pb_h}" "${grpc_cc}" "${grpc_h}"
    COMMAND protobuf::protoc
      --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
      --cpp_out=${gen_dir}
      --grpc_out=${gen_dir}
      --plugin=protoc-gen-grpc=${GRPC_CPP_PLUGIN}
      ${CMAKE_CURRENT_SOURCE_DIR}/${proto}
    DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/${proto}"
    COMMENT "protoc ${proto}")
  list(APPEND msg_srcs "${pb_cc}")
  list(APPEND grpc_srcs "${grpc_cc}")
endforeach()

add_library(dtfcn_proto ${msg_srcs})
target_include_directories(dtfcn_proto PUBLIC "${gen_dir}")
target_link_libraries(dtfcn_proto PUBLIC protobuf::libprotobuf)
target_compile_options(dtfcn_proto PRIVATE -w)

add_library(dtfcn_proto_grpc ${grpc_srcs})
target_link_libraries(dtfcn_proto_grpc PUBLIC dtfcn_proto gRPC::grpc++)
target_compile_options(dtfcn_proto_grpc PRIVATE -w)

# Incremental DTFCN inference for live sessions, batched across sessions.
find_package(Torch REQUIRED CONFIG)
add_library(dtfcn_stream stream_engine.cc)
target_link_libraries(dtfcn_stream PUBLIC dtfcn_package dtfcn_encode PRIVATE ${TORCH_LIBRARIES})
dtfcn_torch_pch(dtfcn_stream)

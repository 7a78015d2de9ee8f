# Training loop, label noise, k-fold cross-validation, checkpoints (and the
# scoring of provisional stream labels, through the streaming engine).
find_package(Torch REQUIRED CONFIG)
add_library(dtfcn_train train.cc)
target_link_libraries(dtfcn_train PUBLIC dtfcn_package dtfcn_stream dtfcn_eval dtfcn_io dtfcn_encode dtfcn_version absl::time PRIVATE ${TORCH_LIBRARIES})
dtfcn_torch_pch(dtfcn_train)

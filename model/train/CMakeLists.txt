# Training one fold: its data (split, normalisation, encoding, label noise),
# the epoch loop and its checkpoints. Evaluation and cross-validation are
# model/eval's dtfcn_evaluation.
find_package(Torch REQUIRED CONFIG)
add_library(dtfcn_train train.cc fold_data.cc checkpoint.cc fine_tune.cc augment.cc)
target_link_libraries(dtfcn_train PUBLIC dtfcn_package dtfcn_io dtfcn_encode dtfcn_version dtfcn_util absl::time PRIVATE ${TORCH_LIBRARIES})
dtfcn_torch_pch(dtfcn_train)

# The training flags of every binary that describes a training run (`dtfcn
# train submit`, `dtfcn-trainer train`): flag definitions and their
# conversion to the spec's messages, no LibTorch, so the tool can link it.
add_library(dtfcn_train_flags train_flags.cc)
target_include_directories(dtfcn_train_flags PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(dtfcn_train_flags PUBLIC dtfcn_proto absl::flags absl::flags_parse)

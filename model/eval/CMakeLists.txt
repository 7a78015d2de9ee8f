# Frame accuracy, edit score, F1@k, per-class scores, confusion; temperature scaling; novelty scores;
# gait events scored against a lab's, and the Zeni rule. No LibTorch.
add_library(dtfcn_eval calibration.cc gait_score.cc gait_table.cc hybrid_strikes.cc metrics.cc novelty.cc zeni.cc)
target_link_libraries(dtfcn_eval PUBLIC dtfcn_io dtfcn_encode absl::strings absl::str_format)

# A trained network's figures on labelled takes (a fold's, a published
# model's; real walking trials against their foot events), and k-fold cross-validation (train each fold, evaluate it, pool
# the folds). Provisional labels are scored with the streaming engine.
find_package(Torch REQUIRED CONFIG)
add_library(dtfcn_evaluation evaluate.cc cross_validation.cc gait_trials.cc)
target_link_libraries(dtfcn_evaluation PUBLIC dtfcn_train dtfcn_stream dtfcn_package dtfcn_eval PRIVATE ${TORCH_LIBRARIES})
dtfcn_torch_pch(dtfcn_evaluation)

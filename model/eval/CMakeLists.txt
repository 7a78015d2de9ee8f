# Frame accuracy, edit score, F1@k, per-class scores, confusion; temperature scaling; novelty scores. No LibTorch.
add_library(dtfcn_eval calibration.cc metrics.cc novelty.cc)
target_link_libraries(dtfcn_eval PUBLIC dtfcn_io absl::strings absl::str_format)

# Motion -> motion image: joint mapping, resampling, normalisation. No LibTorch.
add_library(dtfcn_encode encode.cc)
target_link_libraries(dtfcn_encode PUBLIC dtfcn_io dtfcn_proto absl::status absl::statusor absl::strings)

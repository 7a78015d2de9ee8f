# Motion -> motion image: skeleton maps onto the canonical body, joint mapping, resampling, normalisation. No LibTorch.
add_library(dtfcn_encode auto_map.cc body.cc encode.cc)
target_link_libraries(dtfcn_encode PUBLIC dtfcn_io dtfcn_proto absl::status absl::statusor absl::strings absl::flat_hash_map)

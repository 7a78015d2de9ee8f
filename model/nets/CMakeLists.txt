# The networks (LibTorch modules). <torch/torch.h> is included only in .cc
# files; the build's one precompiled LibTorch header is made for this target
# and reused by the others (dtfcn_torch_pch in the top CMakeLists.txt).
find_package(Torch REQUIRED CONFIG)

add_library(dtfcn_nets networks.cc)
target_link_libraries(dtfcn_nets PUBLIC dtfcn_util dtfcn_proto absl::status absl::statusor absl::strings
                                  PRIVATE ${TORCH_LIBRARIES})
dtfcn_torch_pch(dtfcn_nets)

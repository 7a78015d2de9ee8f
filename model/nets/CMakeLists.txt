# The networks (LibTorch modules). <torch/torch.h> is included only in .cc
# files; a precompiled header keeps the two-core build tolerable.
find_package(Torch REQUIRED CONFIG)

add_library(dtfcn_nets networks.cc)
target_link_libraries(dtfcn_nets PUBLIC dtfcn_util dtfcn_proto absl::status absl::statusor absl::strings
                                  PRIVATE ${TORCH_LIBRARIES})
target_precompile_headers(dtfcn_nets PRIVATE <torch/torch.h>)

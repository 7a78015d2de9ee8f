# Model packages (card + weights), atomic publication, and Servable inference.
find_package(Torch REQUIRED CONFIG)
add_library(dtfcn_package package.cc servable.cc)
target_link_libraries(dtfcn_package PUBLIC dtfcn_nets dtfcn_encode dtfcn_eval dtfcn_util dtfcn_proto PRIVATE ${TORCH_LIBRARIES})
dtfcn_torch_pch(dtfcn_package)

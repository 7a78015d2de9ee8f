# Versions on disk: polling, background loads with warm-up, atomic swaps, handles.
add_library(dtfcn_repository repository.cc)
target_link_libraries(dtfcn_repository PUBLIC dtfcn_package dtfcn_stream absl::synchronization absl::time absl::strings)

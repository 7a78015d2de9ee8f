# Small helpers shared by every model/ library: status macros, file I/O, hashing.
add_library(dtfcn_util crash_point.cc file_util.cc sha256.cc)
target_include_directories(dtfcn_util PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(dtfcn_util PUBLIC absl::status absl::statusor absl::strings)

# Motion data: BVH read/write, C3D read (and point-data write), forward kinematics, labels, datasets.
add_library(dtfcn_io
  asf_amc.cc
  bvh.cc
  c3d.cc
  dataset.cc
  gait.cc
  kinematics.cc
  labels.cc
  motion.cc
  motion_file.cc
  motion_proto.cc
)
target_link_libraries(dtfcn_io
  PUBLIC dtfcn_util dtfcn_proto absl::status absl::statusor absl::flat_hash_map
         absl::flat_hash_set absl::strings absl::str_format)

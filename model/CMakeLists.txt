# The ML library: no gRPC here. Each folder is one library target.
add_subdirectory(util)
add_subdirectory(io)
add_subdirectory(encode)
add_subdirectory(nets)
add_subdirectory(eval)
add_subdirectory(package)
add_subdirectory(train)
add_subdirectory(stream)

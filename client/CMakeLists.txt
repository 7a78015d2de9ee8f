# The C++ client library and the `dtfcn` command-line tool.
add_subdirectory(lib)
add_subdirectory(cli)
add_subdirectory(examples)

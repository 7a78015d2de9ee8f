# The `dtfcn` command-line tool (and, later, the C++ client library).
add_subdirectory(cli)

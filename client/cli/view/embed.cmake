# Writes a C++ source defining `NAME` as the text of IN (a page template),
# so that the dtfcn tool carries its pages without files beside it.
#   cmake -DIN=page.html -DOUT=page.cc -DNAME=kPage -P embed.cmake
file(READ "${IN}" text)
file(WRITE "${OUT}" "// Generated from ${IN} by embed.cmake; edit that file.\n"
                    "namespace dtfcn::cli {\nextern const char ${NAME}[];\n"
                    "const char ${NAME}[] = R\"dtfcn_page(${text})dtfcn_page\";\n}  // namespace dtfcn::cli\n")

// `--help` of the services: exits 0 and prints what the binary (or one of
// its commands) takes, from the flags' own definitions, so that the text
// cannot drift from the code.
#ifndef DTFCN_SERVER_COMMON_HELP_H_
#define DTFCN_SERVER_COMMON_HELP_H_

#include <string>
#include <vector>

namespace dtfcn::server {

// True if an argument before any "--" is --help, -h, --helpfull or --helpshort.
bool HelpAsked(int argc, char** argv);

// The first argument that is not a flag (the command), or "" if none; a
// flag's value given as a separate argument is skipped.
std::string CommandOf(int argc, char** argv);

// "flags:" and, for every flag defined in a source file whose path ends in
// one of `files` or named in `names`, "  --name (default V)\n      help",
// sorted by name. A flag whose help starts with `not_for` ("train:", for a
// flag only another command reads) is left out.
std::string FlagList(const std::vector<std::string>& files, const std::vector<std::string>& names = {},
                     const std::string& not_for = "");

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_COMMON_HELP_H_

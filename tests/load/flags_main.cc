// main() of the load and benchmark programs that take absl flags: parses
// them, then runs the program's dtfcn::ProgramMain().
#include "absl/flags/parse.h"

namespace dtfcn {
int ProgramMain();
}

int main(int argc, char** argv) {
  absl::ParseCommandLine(argc, argv);
  return dtfcn::ProgramMain();
}

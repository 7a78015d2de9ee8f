#include "client/cli/moved_commands.h"

#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include "absl/flags/commandlineflag.h"
#include "absl/flags/reflection.h"
#include "client/cli/exit_code.h"

namespace dtfcn::cli {
namespace {

namespace fs = std::filesystem;

bool IsRemoteSubcommand(const std::string& word) {
  return word == "submit" || word == "watch" || word == "list" || word == "cancel";
}

// dtfcn-trainer beside this binary (an install), then where the build tree
// puts it, then "dtfcn-trainer" for a PATH lookup.
std::string TrainerBinary() {
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    for (const fs::path& candidate : {self.parent_path() / "dtfcn-trainer",
                                      self.parent_path() / ".." / ".." / "server" / "trainer" / "dtfcn-trainer"}) {
      if (::access(candidate.c_str(), X_OK) == 0) return candidate.lexically_normal().string();
    }
  }
  return "dtfcn-trainer";
}

// The first operand after argv[1]: an argument that is neither a flag nor
// the value of the flag before it ("" if there is none).
std::string FirstOperand(int argc, char** argv) {
  for (int i = 2; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--") return i + 1 < argc ? argv[i + 1] : "";
    if (!arg.starts_with("-")) return arg;
    if (arg.find('=') != std::string::npos) continue;
    // Its value follows, even one spelt like a subcommand: a flag of ours
    // unless it is a bool; dtfcn-trainer's (unknown here, as --data) always.
    const absl::CommandLineFlag* flag = absl::FindCommandLineFlag(arg.substr(arg.find_first_not_of('-')));
    if (flag == nullptr || !flag->IsOfType<bool>()) ++i;
  }
  return "";
}

}  // namespace

bool IsMovedTrainerCommand(int argc, char** argv) {
  if (argc < 2) return false;
  const std::string command = argv[1];
  if (command == "eval") return true;
  if (command != "train") return false;
  // `dtfcn train submit|watch|list|cancel ...` talks to the service; any
  // other `dtfcn train` (a dataset may be called "list") is the local one.
  return !IsRemoteSubcommand(FirstOperand(argc, argv));
}


int RunMovedTrainerCommand(int argc, char** argv) {
  const std::string command = argv[1];
  for (int i = 2; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--fold" || arg.starts_with("--fold=")) {
      // The only flag whose meaning changed: 1-based here, 0-based as run-fold there.
      std::cerr << "dtfcn: 'dtfcn train --fold N' is now 'dtfcn-trainer train --fold N-1' (0-based, as run-fold)\n";
      return kExitUsage;
    }
  }
  std::cerr << "dtfcn: 'dtfcn " << command << "' is now 'dtfcn-trainer " << command
            << "'; running that (this spelling goes away in the next release)" << std::endl;
  const std::string trainer = TrainerBinary();
  std::vector<char*> args = {const_cast<char*>(trainer.c_str()), argv[1]};
  for (int i = 2; i < argc; ++i) args.push_back(argv[i]);
  args.push_back(nullptr);
  ::execvp(trainer.c_str(), args.data());
  std::cerr << "dtfcn: cannot run " << trainer << " (install dtfcn-trainer beside dtfcn or on PATH): "
            << std::strerror(errno) << "\n";
  return 1;
}

}  // namespace dtfcn::cli

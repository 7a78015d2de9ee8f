#include "server/common/help.h"

#include <algorithm>

#include "absl/flags/commandlineflag.h"
#include "absl/flags/reflection.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"

namespace dtfcn::server {

bool HelpAsked(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    const absl::string_view arg = argv[i];
    if (arg == "--") return false;
    if (arg == "--help" || arg == "-h" || arg == "--helpfull" || arg == "--helpshort" || arg == "-help") return true;
  }
  return false;
}

std::string CommandOf(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    absl::string_view arg = argv[i];
    if (arg == "--") return i + 1 < argc ? argv[i + 1] : "";
    if (!absl::StartsWith(arg, "-")) return std::string(arg);
    if (absl::StrContains(arg, '=')) continue;
    // "--name value": skip the value unless the flag is a bool (or unknown).
    const absl::string_view name = arg.substr(arg.find_first_not_of('-'));
    const absl::CommandLineFlag* flag = absl::FindCommandLineFlag(name);
    if (flag != nullptr && !flag->IsOfType<bool>()) ++i;
  }
  return "";
}

std::string FlagList(const std::vector<std::string>& files, const std::vector<std::string>& names,
                     const std::string& not_for) {
  std::vector<const absl::CommandLineFlag*> chosen;
  for (const auto& entry : absl::GetAllFlags()) {
    const absl::CommandLineFlag* flag = entry.second;
    const std::string file = flag->Filename();
    const bool by_file =
        std::any_of(files.begin(), files.end(), [&](const std::string& f) { return absl::EndsWith(file, f); });
    const bool by_name = std::find(names.begin(), names.end(), std::string(entry.first)) != names.end();
    const bool elsewhere = !not_for.empty() && absl::StartsWith(flag->Help(), not_for);
    if ((by_file || by_name) && !elsewhere) chosen.push_back(flag);
  }
  std::sort(chosen.begin(), chosen.end(), [](auto* a, auto* b) { return a->Name() < b->Name(); });
  std::string out = "flags:\n";
  for (const absl::CommandLineFlag* flag : chosen) {
    const std::string value = flag->DefaultValue();
    absl::StrAppend(&out, "  --", flag->Name(), " (default ", value.empty() ? "\"\"" : value, ")\n      ",
                    flag->Help(), "\n");
  }
  return out;
}

}  // namespace dtfcn::server

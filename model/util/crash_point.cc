#include "model/util/crash_point.h"

#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <string>

#include "absl/strings/numbers.h"

namespace dtfcn {
namespace {

struct Selection {
  std::string name;  // empty: no crash point selected
  int pass = 1;
  std::atomic<int> seen{0};
};

Selection& Selected() {
  static Selection* const selection = [] {
    auto* s = new Selection;
    const char* env = std::getenv("DTFCN_CRASH_AT");
    if (env == nullptr) return s;
    const std::string value = env;
    const size_t colon = value.rfind(':');
    int pass = 1;
    if (colon != std::string::npos && absl::SimpleAtoi(value.substr(colon + 1), &pass) && pass >= 1) {
      s->name = value.substr(0, colon);
      s->pass = pass;
    } else {
      s->name = value;
    }
    return s;
  }();
  return *selection;
}

}  // namespace

void CrashPoint(absl::string_view name) {
  Selection& s = Selected();
  if (s.name.empty() || name != s.name) return;
  if (s.seen.fetch_add(1, std::memory_order_relaxed) + 1 != s.pass) return;
  ::kill(::getpid(), SIGKILL);
  ::_exit(137);  // not reached
}

}  // namespace dtfcn

#include "model/util/crash_point.h"

#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <thread>
#include <cstdlib>
#include <stdexcept>
#include <string>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"

namespace dtfcn {

#if DTFCN_FAULT_POINTS

namespace {

struct Selection {
  std::string name;  // empty: no point selected
  int pass = 1;
  std::atomic<int> seen{0};

  // True at the selected pass of `point`.
  bool Hit(absl::string_view point) {
    if (name.empty() || point != name) return false;
    return seen.fetch_add(1, std::memory_order_relaxed) + 1 == pass;
  }
};

// "NAME" or "NAME:N" from the environment variable `variable`.
Selection* ParseSelection(const char* variable) {
  auto* s = new Selection;
  const char* env = std::getenv(variable);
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
}

}  // namespace

void CrashPoint(absl::string_view name) {
  static Selection* const selection = ParseSelection("DTFCN_CRASH_AT");
  if (!selection->Hit(name)) return;
  ::kill(::getpid(), SIGKILL);
  ::_exit(137);  // not reached
}

void ThrowPoint(absl::string_view name) {
  static Selection* const selection = ParseSelection("DTFCN_THROW_AT");
  if (selection->Hit(name)) throw std::runtime_error(absl::StrCat("injected fault at ", name, " (DTFCN_THROW_AT)"));
}

void PausePoint(absl::string_view name) {
  struct Pause {
    std::string name;
    double seconds = 0;
  };
  static const Pause* const pause = [] {
    auto* p = new Pause;
    const char* env = std::getenv("DTFCN_PAUSE_AT");
    if (env == nullptr) return p;
    const std::string value = env;
    const size_t colon = value.rfind(':');
    if (colon != std::string::npos && absl::SimpleAtod(value.substr(colon + 1), &p->seconds) && p->seconds > 0) {
      p->name = value.substr(0, colon);
    }
    return p;
  }();
  if (pause->name.empty() || name != pause->name) return;
  std::this_thread::sleep_for(std::chrono::duration<double>(pause->seconds));
}

bool FaultPointsBuiltIn() { return true; }

#else  // a production build: the points are empty and read no environment

void CrashPoint(absl::string_view) {}
void ThrowPoint(absl::string_view) {}
void PausePoint(absl::string_view) {}
bool FaultPointsBuiltIn() { return false; }

#endif  // DTFCN_FAULT_POINTS

}  // namespace dtfcn

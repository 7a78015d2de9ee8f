#include "server/common/stop_signal.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>

namespace dtfcn::server {
namespace {

std::atomic<bool> stop_requested{false};
int wake_pipe[2] = {-1, -1};

// Async-signal-safe: an atomic store and a write().
void OnStopSignal(int) {
  stop_requested.store(true);
  const char byte = 1;
  [[maybe_unused]] ssize_t n = ::write(wake_pipe[1], &byte, 1);
}

}  // namespace

void InstallStopSignalHandlers() {
  if (::pipe2(wake_pipe, O_CLOEXEC | O_NONBLOCK) != 0) return;  // WaitForStopSignal then just sleeps and polls the flag
  struct sigaction action = {};
  action.sa_handler = OnStopSignal;
  sigemptyset(&action.sa_mask);
  action.sa_flags = SA_RESTART;
  ::sigaction(SIGTERM, &action, nullptr);
  ::sigaction(SIGINT, &action, nullptr);
}

bool WaitForStopSignal(absl::Duration timeout) {
  if (stop_requested.load()) return true;
  if (wake_pipe[0] < 0) {
    ::usleep(static_cast<useconds_t>(absl::ToInt64Microseconds(timeout)));
  } else {
    pollfd pfd{wake_pipe[0], POLLIN, 0};
    if (::poll(&pfd, 1, static_cast<int>(absl::ToInt64Milliseconds(timeout))) > 0) {
      char buffer[16];
      while (::read(wake_pipe[0], buffer, sizeof buffer) > 0) {
      }
    }
  }
  return stop_requested.load();
}

}  // namespace dtfcn::server

// Starts a real service binary on loopback (port 0), reads back the ports
// it chose from its first output line, and stops it with a signal.
#ifndef DTFCN_TESTS_INTEGRATION_SERVER_PROCESS_H_
#define DTFCN_TESTS_INTEGRATION_SERVER_PROCESS_H_

#include <sys/types.h>

#include <cstdint>
#include <string>
#include <vector>

namespace dtfcn::testing {

class ServerProcess {
 public:
  // argv[0] is the binary. Waits up to 120 s for "listening on HOST:PORT" and
  // "metrics on HOST:PORT" in its output (generous: sanitized binaries beside
  // other tests on a loaded two-core CI machine).
  explicit ServerProcess(std::vector<std::string> argv);
  ~ServerProcess();  // SIGKILL if still running

  bool started() const { return port_ > 0; }
  int port() const { return port_; }
  int metrics_port() const { return metrics_port_; }
  pid_t pid() const { return pid_; }
  // Resident memory of the process in bytes, from /proc (0 if unknown).
  int64_t ResidentBytes() const;
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }
  // Sends `signal` and waits for the exit status (-1 if it did not exit in time).
  int Stop(int signal, double timeout_seconds = 30);
  // Waits for the process to end by itself: its exit status (as Stop), or -1
  // on timeout. Also for a process that ended before it started listening.
  int WaitForExit(double timeout_seconds);
  // What the process printed so far (stdout and stderr).
  std::string output() const;
  // Waits until the output contains `text`; false on timeout.
  bool WaitForOutput(const std::string& text, double timeout_seconds = 30) const;

 private:
  pid_t pid_ = -1;
  int exit_status_ = -1;  // once reaped
  int port_ = 0, metrics_port_ = 0;
  std::string log_path_;
};

// GET http://127.0.0.1:port/path; empty on failure.
std::string HttpGet(int port, const std::string& path);
// The value of one series (name and labels exactly as printed, e.g.
// `dtfcn_active_streams` or `x_total{model="a",version="1"}`) on a /metrics
// page; -1 if the page does not have it.
double MetricValue(const std::string& page, const std::string& series);

// Starts argv (argv[0] the binary) with stdout and stderr into `log_path`;
// returns the pid, or -1 if the log cannot be opened or fork fails.
pid_t SpawnProcess(std::vector<std::string> argv, const std::string& log_path);
// Waits for the process: its exit code, or 128 + the signal that ended it
// (127 for a pid SpawnProcess did not start).
int WaitProcess(pid_t pid);
// A TCP port on 127.0.0.1 that was free a moment ago (for programs that cannot take port 0).
int FreePort();

// Writes test certificates into `dir` with the openssl command line: ca.pem
// (ca.key), server.pem/server.key for localhost and 127.0.0.1, and
// client.pem/client.key, both signed by the CA. False if openssl failed.
bool MakeTestCertificates(const std::string& dir);

}  // namespace dtfcn::testing

#endif  // DTFCN_TESTS_INTEGRATION_SERVER_PROCESS_H_

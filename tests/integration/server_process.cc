#include "tests/integration/server_process.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <regex>
#include <sstream>
#include <thread>

namespace dtfcn::testing {

ServerProcess::ServerProcess(std::vector<std::string> argv) {
  char tmpl[] = "/tmp/dtfcn_server_log_XXXXXX";
  ::close(::mkstemp(tmpl));
  log_path_ = tmpl;
  pid_ = SpawnProcess(std::move(argv), log_path_);
  if (pid_ <= 0) {
    pid_ = -1;
    exit_status_ = 127;
    return;
  }
  const std::regex listening("listening on [0-9.]+:([0-9]+)"), metrics("metrics on [0-9.]+:([0-9]+)");
  for (int i = 0; i < 1200; ++i) {
    const std::string out = output();
    std::smatch a, b;
    if (std::regex_search(out, a, listening) && std::regex_search(out, b, metrics)) {
      port_ = std::stoi(a[1]);
      metrics_port_ = std::stoi(b[1]);
      return;
    }
    int status = 0;
    if (::waitpid(pid_, &status, WNOHANG) == pid_) {
      pid_ = -1;
      exit_status_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      return;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
}

ServerProcess::~ServerProcess() {
  if (pid_ > 0) {
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, nullptr, 0);
  }
  ::unlink(log_path_.c_str());
}

int64_t ServerProcess::ResidentBytes() const {
  std::ifstream status("/proc/" + std::to_string(pid_) + "/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::stoll(line.substr(6)) * 1024;  // "VmRSS:  1234 kB"
  }
  return 0;
}

int ServerProcess::Stop(int signal, double timeout_seconds) {
  if (pid_ <= 0) return -1;
  ::kill(pid_, signal);
  return WaitForExit(timeout_seconds);
}

int ServerProcess::WaitForExit(double timeout_seconds) {
  if (pid_ <= 0) return exit_status_;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_seconds);
  while (std::chrono::steady_clock::now() < deadline) {
    int status = 0;
    if (::waitpid(pid_, &status, WNOHANG) == pid_) {
      pid_ = -1;
      exit_status_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      return exit_status_;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return -1;
}

std::string ServerProcess::output() const {
  std::ifstream in(log_path_);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

bool ServerProcess::WaitForOutput(const std::string& text, double timeout_seconds) const {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_seconds);
  while (output().find(text) == std::string::npos) {
    if (std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return true;
}

std::string HttpGet(int port, const std::string& path) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(port));
  ::inet_pton(AF_INET, "127.0.0.1", &addr.sin_addr);
  std::string response;
  if (::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) == 0) {
    const std::string request = "GET " + path + " HTTP/1.0\r\nHost: localhost\r\n\r\n";
    ::send(fd, request.data(), request.size(), MSG_NOSIGNAL);
    char buf[65536];
    ssize_t n;
    while ((n = ::recv(fd, buf, sizeof(buf), 0)) > 0) response.append(buf, static_cast<size_t>(n));
  }
  ::close(fd);
  return response;
}

double MetricValue(const std::string& page, const std::string& series) {
  for (size_t at = page.find(series + " "); at != std::string::npos; at = page.find(series + " ", at + 1)) {
    if (at == 0 || page[at - 1] == '\n') return std::atof(page.c_str() + at + series.size() + 1);
  }
  return -1;
}

pid_t SpawnProcess(std::vector<std::string> argv, const std::string& log_path) {
  // Everything that allocates happens before fork(): the tests have other
  // threads, and a child forked while one of them held the allocator's lock
  // would hang in malloc before it reached execv.
  std::vector<char*> args;
  for (std::string& a : argv) args.push_back(a.data());
  args.push_back(nullptr);
  const int fd = ::open(log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return -1;
  const pid_t parent = ::getpid();
  const pid_t pid = ::fork();
  if (pid == 0) {
    // A test that dies (a crash, a timeout's SIGKILL) takes its services with
    // it: the kernel sends SIGKILL when the forking thread ends. Tests spawn
    // from the thread that runs them. A parent gone before this line is caught
    // by the getppid() check.
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (::getppid() != parent) _exit(127);
    ::dup2(fd, 1);  // dup2 clears O_CLOEXEC on the copies
    ::dup2(fd, 2);
    ::execv(args[0], args.data());
    _exit(127);
  }
  ::close(fd);
  return pid;
}

int WaitProcess(pid_t pid) {
  if (pid <= 0) return 127;  // never started: waitpid(-1) would reap some other child
  int status = 0;
  ::waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

int FreePort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof(addr);
  int port = 0;
  if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) == 0 &&
      ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len) == 0) {
    port = ntohs(addr.sin_port);
  }
  ::close(fd);
  return port;
}

bool MakeTestCertificates(const std::string& dir) {
  const std::string key = " -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes";
  const std::string script =
      "set -e; cd '" + dir + "'; " +
      "openssl req -x509" + key + " -keyout ca.key -out ca.pem -days 2 -subj /CN=dtfcn-test-ca; " +
      "openssl req" + key + " -keyout server.key -out server.csr -subj /CN=localhost; " +
      "printf 'subjectAltName=DNS:localhost,IP:127.0.0.1' > san.ext; " +
      "openssl x509 -req -in server.csr -CA ca.pem -CAkey ca.key -CAcreateserial -out server.pem -days 2 -extfile san.ext; " +
      "openssl req" + key + " -keyout client.key -out client.csr -subj /CN=dtfcn-test-client; " +
      "openssl x509 -req -in client.csr -CA ca.pem -CAkey ca.key -CAcreateserial -out client.pem -days 2";
  return std::system(("bash -c \"" + script + "\" >/dev/null 2>&1").c_str()) == 0;
}

}  // namespace dtfcn::testing

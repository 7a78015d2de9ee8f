#include "server/common/metrics.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <malloc.h>
#include <poll.h>

#include <cerrno>
#include <cstring>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "model/util/version.h"
#include "prometheus/text_serializer.h"

namespace dtfcn::server {

absl::StatusOr<std::unique_ptr<ServerMetrics>> ServerMetrics::Create(const std::string& bind_address,
                                                                     const std::string& service) {
  std::unique_ptr<ServerMetrics> m(new ServerMetrics);
  m->registry_ = std::make_shared<prometheus::Registry>();
  const size_t colon = bind_address.rfind(':');
  int port = -1;
  if (colon == std::string::npos || !absl::SimpleAtoi(bind_address.substr(colon + 1), &port) || port < 0 ||
      port > 65535) {
    return absl::InvalidArgumentError(absl::StrCat("metrics address '", bind_address, "' is not HOST:PORT"));
  }
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(port));
  if (::inet_pton(AF_INET, bind_address.substr(0, colon).c_str(), &addr.sin_addr) != 1) {
    return absl::InvalidArgumentError(absl::StrCat("metrics host in '", bind_address, "' is not an IPv4 address"));
  }
  m->listen_fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  const int one = 1;
  ::setsockopt(m->listen_fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof(one));
  socklen_t len = sizeof(addr);
  if (m->listen_fd_ < 0 || ::bind(m->listen_fd_, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0 ||
      ::listen(m->listen_fd_, 16) != 0 || ::getsockname(m->listen_fd_, reinterpret_cast<sockaddr*>(&addr), &len) != 0) {
    return absl::UnavailableError(absl::StrCat("cannot serve metrics on ", bind_address, ": ", std::strerror(errno)));
  }
  m->port_ = ntohs(addr.sin_port);
  prometheus::Registry& r = *m->registry_;
  m->requests_ = &prometheus::BuildCounter().Name("dtfcn_requests_total").Help("Finished RPCs.").Register(r);
  m->latency_ = &prometheus::BuildHistogram()
                     .Name("dtfcn_request_duration_seconds")
                     .Help("RPC latency from arrival to the final status.")
                     .Register(r);
  m->frames_ = &prometheus::BuildCounter()
                    .Name("dtfcn_frames_segmented_total")
                    .Help("Input frames given final labels, per model version.")
                    .Register(r);
  m->checked_frames_ = &prometheus::BuildCounter()
                            .Name("dtfcn_novelty_checked_frames_total")
                            .Help("Input frames checked for motion unlike the version's training data.")
                            .Register(r);
  m->unknown_frames_ = &prometheus::BuildCounter()
                            .Name("dtfcn_unknown_frames_total")
                            .Help("Input frames labelled unknown: unlike the version's training data.")
                            .Register(r);
  m->heldout_unknown_ = &prometheus::BuildGauge()
                             .Name("dtfcn_model_heldout_unknown_fraction")
                             .Help("The fraction of held-out frames the version flagged unknown in cross-validation.")
                             .Register(r);
  m->take_unknown_ = &prometheus::BuildHistogram()
                          .Name("dtfcn_take_unknown_fraction")
                          .Help("Per take (a Segment call or a whole stream): its frames labelled unknown over its frames.")
                          .Register(r);
  m->loads_ = &prometheus::BuildCounter().Name("dtfcn_model_loads_total").Help("Model version load attempts.").Register(r);
  m->load_seconds_ = &prometheus::BuildHistogram()
                          .Name("dtfcn_model_load_duration_seconds")
                          .Help("Load plus warm-up time of a model version.")
                          .Register(r);
  m->loaded_versions_ =
      &prometheus::BuildGauge().Name("dtfcn_loaded_versions").Help("Ready versions per model.").Register(r);
  m->ready_ = &prometheus::BuildGauge()
                   .Name("dtfcn_ready")
                   .Help("1 while the service takes calls (dtfcn-server: a model version is ready and it is not draining).")
                   .Register(r)
                   .Add({});
  m->internal_errors_ = &prometheus::BuildCounter()
                             .Name("dtfcn_internal_errors_total")
                             .Help("Exceptions caught in the service's own code; each ended one call with INTERNAL.")
                             .Register(r);
  m->heap_in_use_ = &prometheus::BuildGauge()
                         .Name("dtfcn_heap_in_use_bytes")
                         .Help("Bytes malloc has handed out and not had back (glibc mallinfo2, at the scrape; 0 under "
                               "another allocator, e.g. AddressSanitizer's).")
                         .Register(r)
                         .Add({});
  m->heap_held_ = &prometheus::BuildGauge()
                       .Name("dtfcn_heap_held_bytes")
                       .Help("Bytes malloc holds from the system, in use or free for reuse (mallinfo2, at the "
                             "scrape): the service keeps freed memory for reuse, so RSS follows this, not the bytes in use.")
                       .Register(r)
                       .Add({});
  m->active_streams_ = &prometheus::BuildGauge()
                            .Name("dtfcn_active_streams")
                            .Help("Open StreamSegment sessions.")
                            .Register(r)
                            .Add({});
  m->step_sessions_ = &prometheus::BuildHistogram()
                           .Name("dtfcn_stream_step_sessions")
                           .Help("Sessions advanced together in one batched streaming step.")
                           .Register(r)
                           .Add({}, prometheus::Histogram::BucketBoundaries{1, 2, 4, 8, 16, 32, 64, 128, 256, 512, 1024, 2048, 4096});
  m->final_label_delay_ =
      &prometheus::BuildHistogram()
           .Name("dtfcn_stream_final_label_delay_seconds")
           .Help("Streaming: from the arrival of the frames that made labels final to sending those labels.")
           .Register(r)
           .Add({}, prometheus::Histogram::BucketBoundaries{0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1});
  m->step_seconds_ =
      &prometheus::BuildHistogram()
           .Name("dtfcn_stream_step_seconds")
           .Help("Wall time of one streaming step on the scheduler thread (all model versions' batches).")
           .Register(r)
           .Add({}, prometheus::Histogram::BucketBoundaries{0.0001, 0.00025, 0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025,
                                                            0.05, 0.1});
  m->stream_load_ = &prometheus::BuildGauge()
                         .Name("dtfcn_stream_load")
                         .Help("Streaming load over the last half second, as admission reads it: the larger of the stream "
                               "scheduler's busy share and the process's CPU share of its cores (1: at capacity).")
                         .Register(r)
                         .Add({});
  m->stream_backlog_ = &prometheus::BuildGauge()
                            .Name("dtfcn_stream_backlog_seconds")
                            .Help("Longest wait of a session with new frames for its step, over the last half second.")
                            .Register(r)
                            .Add({});
  auto& admissions = prometheus::BuildCounter()
                         .Name("dtfcn_stream_admissions_total")
                         .Help("Engine sessions (performers) stream configs asked for, by result: admitted, or "
                               "refused because the measured load would pass its bound.")
                         .Register(r);
  m->admitted_ = &admissions.Add({{"result", "admitted"}});
  m->refused_ = &admissions.Add({{"result", "refused"}});
  m->idle_rescues_ = &prometheus::BuildCounter()
                          .Name("dtfcn_stream_idle_rescues_total")
                          .Help("Streams the 250 ms idle check stepped because their input had waited a whole check "
                                "with no step taking it: a lost wake-up (a bug), or a scheduler that far behind.")
                          .Register(r)
                          .Add({});
  prometheus::BuildGauge()
      .Name("dtfcn_build_info")
      .Help("Always 1; the labels say what is running.")
      .Register(r)
      .Add({{"service", service}, {"version", ProductVersion()}})
      .Set(1);
  m->http_ = std::thread([p = m.get()] { p->ServeHttp(); });
  return m;
}

ServerMetrics::~ServerMetrics() {
  stop_ = true;
  if (http_.joinable()) http_.join();
  if (listen_fd_ >= 0) ::close(listen_fd_);
}

// One connection at a time: Prometheus scrapes rarely and the page is small.
void ServerMetrics::ServeHttp() {
  while (!stop_) {
    pollfd pfd{listen_fd_, POLLIN, 0};
    if (::poll(&pfd, 1, 200) <= 0) continue;
    const int fd = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC);
    if (fd < 0) continue;
    timeval timeout{2, 0};
    ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof(timeout));
    char request[2048];
    const ssize_t n = ::recv(fd, request, sizeof(request) - 1, 0);
    std::string body, status = "200 OK", type = "text/plain; version=0.0.4";
    if (n > 0) {
      request[n] = 0;
      const absl::string_view line(request, static_cast<size_t>(n));
      if (absl::StartsWith(line, "GET /metrics")) {
        const struct mallinfo2 heap = mallinfo2();  // walks every arena: per scrape, not per call
        heap_in_use_->Set(static_cast<double>(heap.uordblks + heap.hblkhd));
        heap_held_->Set(static_cast<double>(heap.arena + heap.hblkhd));
        body = prometheus::TextSerializer().Serialize(registry_->Collect());
      } else if (absl::StartsWith(line, "GET /healthz")) {
        body = "ok\n";
      } else {
        status = "404 Not Found";
        body = "try /metrics\n";
      }
    }
    const std::string response = absl::StrCat("HTTP/1.0 ", status, "\r\nContent-Type: ", type,
                                              "\r\nContent-Length: ", body.size(), "\r\nConnection: close\r\n\r\n", body);
    size_t sent = 0;
    while (sent < response.size()) {
      const ssize_t w = ::send(fd, response.data() + sent, response.size() - sent, MSG_NOSIGNAL);
      if (w <= 0) break;
      sent += static_cast<size_t>(w);
    }
    ::close(fd);
  }
}

void ServerMetrics::RecordRequest(const std::string& method, const std::string& model, int64_t version,
                                  const std::string& code, double seconds) {
  const std::string version_label = version > 0 ? absl::StrCat(version) : "";
  requests_->Add({{"method", method}, {"model", model}, {"version", version_label}, {"code", code}}).Increment();
  static const prometheus::Histogram::BucketBoundaries kBuckets = {0.001, 0.0025, 0.005, 0.01, 0.025, 0.05,
                                                                   0.1,   0.25,   0.5,   1,    2.5,   10};
  latency_->Add({{"method", method}}, kBuckets).Observe(seconds);
}

void ServerMetrics::AddFramesSegmented(const std::string& model, int64_t version, int64_t frames) {
  frames_->Add({{"model", model}, {"version", absl::StrCat(version)}}).Increment(static_cast<double>(frames));
}

void ServerMetrics::AddUnknownFrames(const std::string& model, int64_t version, int64_t checked, int64_t unknown,
                                     double heldout_fraction) {
  const prometheus::Labels labels = {{"model", model}, {"version", absl::StrCat(version)}};
  checked_frames_->Add(labels).Increment(static_cast<double>(checked));
  unknown_frames_->Add(labels).Increment(static_cast<double>(unknown));
  if (heldout_fraction >= 0) heldout_unknown_->Add(labels).Set(heldout_fraction);
}

void ServerMetrics::RecordTakeUnknownFraction(const std::string& model, double fraction) {
  static const prometheus::Histogram::BucketBoundaries kBuckets = {0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1};
  take_unknown_->Add({{"model", model}}, kBuckets).Observe(fraction);
}

void ServerMetrics::RecordModelLoad(const std::string& model, bool ok, double seconds) {
  loads_->Add({{"model", model}, {"result", ok ? "success" : "failure"}}).Increment();
  static const prometheus::Histogram::BucketBoundaries kBuckets = {0.01, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30};
  load_seconds_->Add({{"model", model}}, kBuckets).Observe(seconds);
}

void ServerMetrics::SetLoadedVersions(const std::map<std::string, int64_t>& ready_per_model) {
  std::lock_guard<std::mutex> lock(exported_mu_);
  for (const std::string& model : exported_models_) {
    if (!ready_per_model.contains(model)) loaded_versions_->Add({{"model", model}}).Set(0);
  }
  for (const auto& [model, versions] : ready_per_model) {
    loaded_versions_->Add({{"model", model}}).Set(static_cast<double>(versions));
    exported_models_.insert(model);
  }
}

void ServerMetrics::SetReady(bool ready) { ready_->Set(ready ? 1 : 0); }

void ServerMetrics::RecordInternalError(const std::string& where) { internal_errors_->Add({{"where", where}}).Increment(); }

void ServerMetrics::RecordStreamStep(int64_t sessions) { step_sessions_->Observe(static_cast<double>(sessions)); }

void ServerMetrics::RecordFinalLabelDelay(double seconds) { final_label_delay_->Observe(seconds); }

void ServerMetrics::RecordStreamStepSeconds(double seconds) { step_seconds_->Observe(seconds); }

void ServerMetrics::SetStreamLoad(double busy, double backlog_seconds) {
  stream_load_->Set(busy);
  stream_backlog_->Set(backlog_seconds);
}

void ServerMetrics::RecordStreamIdleRescue() { idle_rescues_->Increment(); }

void ServerMetrics::RecordStreamAdmission(bool admitted, int64_t sessions) {
  (admitted ? admitted_ : refused_)->Increment(static_cast<double>(sessions));
}

}  // namespace dtfcn::server

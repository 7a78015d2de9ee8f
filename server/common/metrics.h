// Prometheus metrics of a dtfcn service, served over HTTP at /metrics on
// their own port by a small built-in HTTP/1.0 responder (civetweb, which
// prometheus-cpp's Exposer uses, refused to start inside our servers and
// cannot listen on port 0). Names follow Prometheus conventions: dtfcn_ prefix, base
// units, counters ending in _total; labels method, model, version, code.
#ifndef DTFCN_SERVER_COMMON_METRICS_H_
#define DTFCN_SERVER_COMMON_METRICS_H_

#include <atomic>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>

#include "absl/status/statusor.h"
#include "prometheus/counter.h"
#include "prometheus/family.h"
#include "prometheus/gauge.h"
#include "prometheus/histogram.h"
#include "prometheus/registry.h"

namespace dtfcn::server {

class ServerMetrics {
 public:
  // bind_address as "127.0.0.1:0" (0 picks a free port) or "0.0.0.0:9090".
  static absl::StatusOr<std::unique_ptr<ServerMetrics>> Create(const std::string& bind_address,
                                                               const std::string& service);
  int port() const { return port_; }

  // `model` and `version` must name a loaded version, never what a client
  // sent: a call that names no loaded version is counted with model="" and
  // version="" (version 0), so a client cannot add series.
  void RecordRequest(const std::string& method, const std::string& model, int64_t version,
                     const std::string& code, double seconds);
  // Input frames given final labels by a version.
  void AddFramesSegmented(const std::string& model, int64_t version, int64_t frames);
  // Of the frames just counted, `checked` went through a version's
  // novelty check (not disabled by the call) and `unknown` of those were
  // in unknown runs; `heldout_fraction` is the share its card measured on
  // held-out folds (the unknown-motion alert's baseline; negative if none).
  void AddUnknownFrames(const std::string& model, int64_t version, int64_t checked, int64_t unknown,
                        double heldout_fraction);
  // A whole take's unknown frames over its frames: a Segment call, or a
  // stream that delivered all its labels; only where unknown frames are flagged.
  void RecordTakeUnknownFraction(const std::string& model, double fraction);
  void RecordModelLoad(const std::string& model, bool ok, double seconds);
  // Ready versions per model: call with every model the repository lists;
  // a model it no longer lists (its folder removed) drops to 0.
  void SetLoadedVersions(const std::map<std::string, int64_t>& ready_per_model);
  // 1 while the server takes calls (a version is ready, it is not draining):
  // one series per instance, there from the first scrape, for the alert.
  void SetReady(bool ready);
  // An exception that reached a service's own code (not model code's
  // catches), ended that call only, at `where`.
  void RecordInternalError(const std::string& where);
  // Sessions advanced together in one streaming step (the batch size).
  void RecordStreamStep(int64_t sessions);
  // Wall time of one streaming step on the scheduler thread.
  void RecordStreamStepSeconds(double seconds);
  // The scheduler's load over its last window (StreamLoad): the share of
  // it spent stepping, and the longest a woken session waited for its step.
  void SetStreamLoad(double busy, double backlog_seconds);
  // Sessions (performers) a stream config asked for: admitted or refused by load.
  void RecordStreamAdmission(bool admitted, int64_t sessions);
  // A stream the idle check had to step: its input had waited a whole check
  // interval with no step taking it.
  void RecordStreamIdleRescue();
  // From the arrival of the input that made labels final to sending them.
  void RecordFinalLabelDelay(double seconds);
  prometheus::Gauge& active_streams() { return *active_streams_; }
  prometheus::Registry& registry() { return *registry_; }

 private:
  ServerMetrics() = default;
  void ServeHttp();

 public:
  ~ServerMetrics();

 private:
  std::shared_ptr<prometheus::Registry> registry_;
  int listen_fd_ = -1;
  std::atomic<bool> stop_{false};
  std::thread http_;
  int port_ = 0;
  prometheus::Family<prometheus::Counter>* requests_ = nullptr;
  prometheus::Family<prometheus::Histogram>* latency_ = nullptr;
  prometheus::Family<prometheus::Counter>* frames_ = nullptr;
  prometheus::Family<prometheus::Counter>* checked_frames_ = nullptr;
  prometheus::Family<prometheus::Counter>* unknown_frames_ = nullptr;
  prometheus::Family<prometheus::Gauge>* heldout_unknown_ = nullptr;
  prometheus::Family<prometheus::Histogram>* take_unknown_ = nullptr;
  prometheus::Family<prometheus::Counter>* loads_ = nullptr;
  prometheus::Family<prometheus::Histogram>* load_seconds_ = nullptr;
  prometheus::Family<prometheus::Gauge>* loaded_versions_ = nullptr;
  std::set<std::string> exported_models_;  // loaded_versions_ series, guarded by exported_mu_
  std::mutex exported_mu_;
  prometheus::Gauge* ready_ = nullptr;
  prometheus::Family<prometheus::Counter>* internal_errors_ = nullptr;
  prometheus::Gauge* active_streams_ = nullptr;
  prometheus::Histogram* step_sessions_ = nullptr;
  prometheus::Histogram* final_label_delay_ = nullptr;
  prometheus::Histogram* step_seconds_ = nullptr;
  prometheus::Gauge* stream_load_ = nullptr;
  prometheus::Gauge* stream_backlog_ = nullptr;
  prometheus::Counter* admitted_ = nullptr;
  prometheus::Counter* refused_ = nullptr;
  prometheus::Counter* idle_rescues_ = nullptr;
  // Set at each scrape from glibc's mallinfo2: what the process's memory is
  // (RSS alone cannot tell a leak from the allocator keeping its peak).
  prometheus::Gauge* heap_in_use_ = nullptr;
  prometheus::Gauge* heap_held_ = nullptr;
};

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_COMMON_METRICS_H_

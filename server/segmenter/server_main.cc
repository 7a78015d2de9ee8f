// dtfcn-server: serves every model of a model repository over gRPC.
//
//   dtfcn-server --model_repository DIR [--port 8500] [--metrics_port 9090]
//
// SIGTERM/SIGINT: readiness (dtfcn.v1.Segmenter health) goes NOT_SERVING, new calls get UNAVAILABLE,
// running calls get --drain_seconds to finish, then the process exits 0.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <map>
#include <memory>
#include <string>
#include <thread>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/flags/usage.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "grpcpp/ext/proto_server_reflection_plugin.h"
#include "grpcpp/grpcpp.h"
#include "grpcpp/health_check_service_interface.h"
#include "model/nets/networks.h"
#include "model/repository/repository.h"
#include "model/util/log_line.h"
#include "model/util/status_macros.h"
#include "server/common/help.h"
#include "server/common/metrics.h"
#include "server/common/stop_signal.h"
#include "server/common/tls_flags.h"
#include "server/common/work_pool.h"
#include "server/segmenter/segmenter_service.h"

ABSL_FLAG(std::string, model_repository, "", "folder with <model>/<version>/ packages (required)");
ABSL_FLAG(std::string, host, "127.0.0.1", "address to listen on (0.0.0.0 for all interfaces)");
ABSL_FLAG(int, port, 8500, "gRPC port; 0 picks a free one (it is logged)");
ABSL_FLAG(int, metrics_port, 9090, "Prometheus /metrics port; 0 picks a free one");
ABSL_FLAG(double, repository_poll_seconds, 5, "seconds between repository scans; 0 scans once at start");
ABSL_FLAG(std::string, version_policy, "latest", "latest, latest:N, all or specific:V1,V2");
ABSL_FLAG(int, inference_threads, 2, "threads running forward passes");
ABSL_FLAG(int, intra_op_threads, 1, "LibTorch threads per forward pass");
ABSL_FLAG(int, stream_threads, 2, "threads sharing a streaming step when many sessions are live");
ABSL_FLAG(double, stream_step_ms, 1,
          "streaming steps start at most this often (ms); input arriving meanwhile is batched into the next one");
ABSL_FLAG(int, max_queued_requests, 64, "queued Segment calls before RESOURCE_EXHAUSTED");
ABSL_FLAG(int64_t, max_frames, 10 * 60 * 240, "longest take accepted, in frames");
ABSL_FLAG(int, max_message_mb, 256, "largest request message, MiB (1..2047: gRPC counts bytes in an int)");
ABSL_FLAG(int, max_queued_mb, 1024,
          "MiB the queued Segment calls' requests may hold together before RESOURCE_EXHAUSTED (0 = no bound)");
ABSL_FLAG(int, max_streams, 2000,
          "live stream sessions (a performer is one) before RESOURCE_EXHAUSTED, a backstop: the measured load "
          "(--stream_max_load) refuses new sessions first");
ABSL_FLAG(double, stream_max_load, 0.8,
          "refuse new stream sessions (RESOURCE_EXHAUSTED) that would load the stream scheduler past this share "
          "of its time, as measured (0 = admit up to --max_streams)");
ABSL_FLAG(double, stream_max_backlog_ms, 20,
          "refuse new stream sessions while sessions wait longer than this for their steps (ms)");
ABSL_FLAG(int, max_streams_per_peer, 0, "live sessions one client host may hold (0 = only --max_streams applies)");
ABSL_FLAG(double, stream_idle_seconds, 60, "a stream with no message read or written for this long ends (DEADLINE_EXCEEDED)");
ABSL_FLAG(double, drain_seconds, 10, "grace period for running calls on SIGTERM; streams open after it end UNAVAILABLE");
ABSL_FLAG(bool, deadlock_detection, false,
          "check every lock acquisition against the lock order seen so far and abort on a cycle (tests; costs time)");

namespace dtfcn::server {
namespace {

constexpr char kReadyService[] = "dtfcn.v1.Segmenter";

struct Options {
  std::string model_repository, host, version_policy;
  TlsFiles tls;
  int port = 8500, metrics_port = 9090, inference_threads = 2, intra_op_threads = 1, max_queued = 64;
  int stream_threads = 2;
  double stream_step_ms = 1;
  int max_message_mb = 256;
  int max_queued_mb = 1024;
  int max_streams = 2000;
  int max_streams_per_peer = 0;
  double stream_max_load = 0.8, stream_max_backlog_ms = 20;
  double poll_seconds = 5, drain_seconds = 10, stream_idle_seconds = 60;
  int64_t max_frames = 0;
};

absl::Status Run(const Options& o) {
  if (o.model_repository.empty()) return absl::InvalidArgumentError("--model_repository DIR is required");
  if (o.max_message_mb < 1 || o.max_message_mb > 2047) {
    return absl::InvalidArgumentError(absl::StrCat("--max_message_mb must be 1..2047, got ", o.max_message_mb));
  }
  if (o.max_queued_mb < 0) return absl::InvalidArgumentError("--max_queued_mb must be >= 0");
  SetIntraOpThreads(o.intra_op_threads);
  ASSIGN_OR_RETURN(std::unique_ptr<ServerMetrics> metrics,
                   ServerMetrics::Create(absl::StrCat(o.host, ":", o.metrics_port), "dtfcn-server"));
  ASSIGN_OR_RETURN(auto credentials, ServerCredentialsFromFiles(o.tls));

  RepositoryOptions repo_options;
  repo_options.base_path = o.model_repository;
  repo_options.poll_seconds = o.poll_seconds;
  ASSIGN_OR_RETURN(repo_options.policy, ParseVersionPolicy(o.version_policy));
  repo_options.on_load = [m = metrics.get()](const std::string& name, int64_t version, const absl::Status& s,
                                                 double seconds) {
    m->RecordModelLoad(name, s.ok(), seconds);
    LogLine(std::cerr, absl::StrCat(s.ok() ? "loaded " : "failed to load ", name, "/", version, " in ", seconds, " s",
                                    s.ok() ? "" : ": ", s.message()));
  };
  repo_options.on_unload = [](const std::string& name, int64_t version) {
    LogLine(std::cerr, absl::StrCat("unloaded ", name, "/", version));
  };
  ASSIGN_OR_RETURN(std::unique_ptr<ModelRepository> repository, ModelRepository::Create(repo_options));

  WorkPool pool(o.inference_threads, o.max_queued, int64_t{o.max_queued_mb} << 20,
                [m = metrics.get()](const char*) { m->RecordInternalError("work pool"); });
  SegmenterService service(repository.get(), &pool, metrics.get(), SegmenterLimits{.max_frames = o.max_frames},
                           StreamLimits{.max_sessions = o.max_streams,
                                        .max_sessions_per_host = o.max_streams_per_peer,
                                        .idle_timeout = absl::Seconds(o.stream_idle_seconds),
                                        .admission = {.max_load = o.stream_max_load,
                                                      .max_backlog = absl::Milliseconds(o.stream_max_backlog_ms)}},
                           StreamSchedulerOptions{.threads = o.stream_threads,
                                                  .step_interval = absl::Milliseconds(o.stream_step_ms)});

  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  int port = 0;
  builder.AddListeningPort(absl::StrCat(o.host, ":", o.port), credentials, &port);
  builder.SetMaxReceiveMessageSize(o.max_message_mb * 1024 * 1024);
  builder.SetMaxSendMessageSize(o.max_message_mb * 1024 * 1024);
  builder.RegisterService(&service);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (server == nullptr || port == 0) {
    return absl::UnavailableError(absl::StrCat("cannot listen on ", o.host, ":", o.port));
  }
  // "" says the process is alive (Kubernetes' liveness and startup probes):
  // SERVING from here to the end. dtfcn.v1.Segmenter says it is ready for
  // calls (the readiness probe): a model is ready and the server is not
  // draining (proto/README.md).
  grpc::HealthCheckServiceInterface* health = server->GetHealthCheckService();
  health->SetServingStatus(true);
  auto set_ready = [&](bool ready) {
    health->SetServingStatus(kReadyService, ready);
    metrics->SetReady(ready);
  };
  set_ready(repository->AnyReady());
  LogLine(std::cout, absl::StrCat("dtfcn-server listening on ", o.host, ":", port, ", metrics on ", o.host, ":",
                                  metrics->port(), "/metrics, models from ", o.model_repository));

  // Readiness follows the repository; SIGTERM or SIGINT ends the loop.
  while (!WaitForStopSignal(absl::Milliseconds(200))) {
    set_ready(repository->AnyReady());
    std::map<std::string, int64_t> ready_per_model;
    for (const ModelStatus& m : repository->List()) {
      int64_t& ready = ready_per_model[m.name];
      for (const VersionStatus& v : m.versions) ready += v.state == VersionState::kReady;
    }
    metrics->SetLoadedVersions(ready_per_model);
  }
  set_ready(false);
  service.StartDraining();
  LogLine(std::cout, absl::StrCat("dtfcn-server: draining for up to ", o.drain_seconds, " s"));
  // Shutdown() refuses new calls and waits for running ones; streams still
  // open when the grace period ends get UNAVAILABLE (not a bare cancellation),
  // and a second later whatever remains is cancelled.
  const auto grace_end = std::chrono::steady_clock::now() +
                         std::chrono::milliseconds(static_cast<int64_t>(o.drain_seconds * 1000));
  std::thread shutdown([&] {
    server->Shutdown(std::chrono::system_clock::now() +
                     std::chrono::milliseconds(static_cast<int64_t>(o.drain_seconds * 1000) + 1000));
  });
  while (service.live_streams() > 0 && std::chrono::steady_clock::now() < grace_end) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  if (service.live_streams() > 0) {
    LogLine(std::cout, absl::StrCat("dtfcn-server: ending ", service.live_streams(), " open stream(s) with UNAVAILABLE"));
    service.StopStreams();
  }
  shutdown.join();
  server->Wait();
  LogLine(std::cout, "dtfcn-server: stopped");
  return absl::OkStatus();
}

}  // namespace
}  // namespace dtfcn::server

int main(int argc, char** argv) {
  constexpr char kUsage[] = "usage: dtfcn-server --model_repository DIR [--port 8500] [--metrics_port 9090]\n";
  if (dtfcn::server::HelpAsked(argc, argv)) {
    std::cout << kUsage << "\n" << dtfcn::server::FlagList({"server/segmenter/server_main.cc", dtfcn::server::kTlsFlagsFile});
    return 0;
  }
  absl::SetProgramUsageMessage(kUsage);
  absl::ParseCommandLine(argc, argv);
  dtfcn::server::InstallStopSignalHandlers();
  // Debian's Abseil checks every Mutex acquisition for lock-order cycles, a
  // measurable cost at thousands of stream messages a second, so it is off
  // unless asked for; the concurrency tests run with it on. The order is
  // fixed by design (ABSL_ACQUIRED_BEFORE in the headers): a reactor never
  // holds its lock while calling the scheduler.
  absl::SetMutexDeadlockDetectionMode(absl::GetFlag(FLAGS_deadlock_detection) ? absl::OnDeadlockCycle::kAbort
                                                                              : absl::OnDeadlockCycle::kIgnore);

  dtfcn::server::Options o;
  o.model_repository = absl::GetFlag(FLAGS_model_repository);
  o.host = absl::GetFlag(FLAGS_host);
  o.port = absl::GetFlag(FLAGS_port);
  o.metrics_port = absl::GetFlag(FLAGS_metrics_port);
  o.poll_seconds = absl::GetFlag(FLAGS_repository_poll_seconds);
  o.version_policy = absl::GetFlag(FLAGS_version_policy);
  o.inference_threads = absl::GetFlag(FLAGS_inference_threads);
  o.intra_op_threads = absl::GetFlag(FLAGS_intra_op_threads);
  o.stream_threads = absl::GetFlag(FLAGS_stream_threads);
  o.stream_step_ms = absl::GetFlag(FLAGS_stream_step_ms);
  o.max_queued = absl::GetFlag(FLAGS_max_queued_requests);
  o.max_frames = absl::GetFlag(FLAGS_max_frames);
  o.max_message_mb = absl::GetFlag(FLAGS_max_message_mb);
  o.max_queued_mb = absl::GetFlag(FLAGS_max_queued_mb);
  o.drain_seconds = absl::GetFlag(FLAGS_drain_seconds);
  o.stream_idle_seconds = absl::GetFlag(FLAGS_stream_idle_seconds);
  o.max_streams = absl::GetFlag(FLAGS_max_streams);
  o.max_streams_per_peer = absl::GetFlag(FLAGS_max_streams_per_peer);
  o.stream_max_load = absl::GetFlag(FLAGS_stream_max_load);
  o.stream_max_backlog_ms = absl::GetFlag(FLAGS_stream_max_backlog_ms);
  o.tls = dtfcn::server::TlsFilesFromFlags();
  const absl::Status status = dtfcn::server::Run(o);
  if (!status.ok()) dtfcn::LogLine(std::cerr, absl::StrCat("dtfcn-server: ", status.message()));
  // Run() has drained and stopped everything; the static teardown exit()
  // would run next (gRPC and LibTorch thread pools) has nothing left to save.
  std::cout.flush();
  std::cerr.flush();
  std::_Exit(status.ok() ? 0 : 1);
}

// Client library for dtfcn-server and dtfcn-trainer over the generated gRPC
// stubs: channels (plain or TLS), default deadlines, and retries with
// exponential backoff of UNAVAILABLE for idempotent calls. The `dtfcn`
// tool and the integration tests use it.
#ifndef DTFCN_CLIENT_LIB_CLIENT_H_
#define DTFCN_CLIENT_LIB_CLIENT_H_

#include <functional>
#include <memory>
#include <string>
#include <thread>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "dtfcn/v1/segmenter.grpc.pb.h"
#include "dtfcn/v1/trainer.grpc.pb.h"
#include "grpcpp/grpcpp.h"

namespace dtfcn::client {

struct ConnectOptions {
  std::string target = "127.0.0.1:8500";  // HOST:PORT
  // TLS when tls_ca is set (PEM file of the CA that signed the server);
  // tls_cert / tls_key add a client certificate (mTLS).
  std::string tls_ca, tls_cert, tls_key;
  // Bearer token sent with every call (the trainer's --auth_token_file).
  std::string token;
  absl::Duration deadline = absl::Seconds(60);
  int attempts = 4;  // for idempotent calls, on UNAVAILABLE
  // ... and beyond those attempts, keep retrying for this long (a server
  // restarting under a batch job); the pause doubles up to max_backoff.
  absl::Duration retry_for = absl::ZeroDuration();
  absl::Duration first_backoff = absl::Milliseconds(200);
  absl::Duration max_backoff = absl::Seconds(2);
};

absl::StatusOr<std::shared_ptr<grpc::Channel>> Connect(const ConnectOptions& options);

// grpc::Status as absl::Status, with a hint when the service is not there.
absl::Status FromGrpc(const grpc::Status& status, const ConnectOptions& options, absl::string_view service);

class SegmenterClient {
 public:
  static absl::StatusOr<SegmenterClient> Create(const ConnectOptions& options);
  // Retried on UNAVAILABLE (segmenting has no side effects).
  absl::StatusOr<v1::SegmentResponse> Segment(const v1::SegmentRequest& request) const;
  absl::StatusOr<v1::ListModelsResponse> ListModels() const;
  absl::StatusOr<v1::ModelCard> GetModel(const std::string& model, int64_t version) const;
  v1::Segmenter::Stub& stub() const { return *stub_; }
  const ConnectOptions& options() const { return options_; }

 private:
  void Prepare(grpc::ClientContext* context) const;  // the deadline
  ConnectOptions options_;
  std::shared_ptr<v1::Segmenter::Stub> stub_;
};

// A live capture session (StreamSegment): push frames as they are captured;
// every response (ready, labels, segment events) goes to `on_response` on a
// reader thread of the session's own.
class LiveSession {
 public:
  using ResponseCallback = std::function<void(const v1::StreamSegmentResponse&)>;
  // Sends the config; the session's StreamReady arrives through on_response.
  static absl::StatusOr<std::unique_ptr<LiveSession>> Open(const SegmenterClient& client, const v1::StreamConfig& config,
                                                           ResponseCallback on_response);
  ~LiveSession();  // cancels the call if Finish() was not called
  // Frames [n, J, 3] in the config's joint order; false once the stream has ended.
  bool Push(const float* positions, int64_t frames);
  // A chunk of `frames` frames built by the caller (a multi-performer
  // capture: positions of the present performers and absent marks); its
  // first_frame is set here.
  bool PushChunk(v1::FrameChunk chunk, int64_t frames);
  // No more frames: waits for the last labels and returns the stream's status.
  absl::Status Finish();

 private:
  LiveSession() = default;
  ConnectOptions options_;
  grpc::ClientContext context_;
  std::unique_ptr<grpc::ClientReaderWriter<v1::StreamSegmentRequest, v1::StreamSegmentResponse>> stream_;
  std::thread reader_;
  int64_t sent_ = 0;
  int values_per_frame_ = 0;
  bool finished_ = false;
};

class TrainerClient {
 public:
  static absl::StatusOr<TrainerClient> Create(const ConnectOptions& options);
  absl::StatusOr<v1::Job> Submit(const v1::JobSpec& spec) const;  // not retried: it is not idempotent
  absl::StatusOr<v1::Job> Get(const std::string& id) const;
  absl::StatusOr<std::vector<v1::Job>> List(v1::Job::State state) const;
  absl::StatusOr<v1::Job> Cancel(const std::string& id) const;
  // Calls on_event for every event until the job ends; returns the last job.
  absl::StatusOr<v1::Job> Watch(const std::string& id, const std::function<void(const v1::JobEvent&)>& on_event) const;

 private:
  void Prepare(grpc::ClientContext* context, bool with_deadline = true) const;
  ConnectOptions options_;
  std::shared_ptr<v1::Trainer::Stub> stub_;
};

// grpc.health.v1 status of `service` ("" = the whole server): SERVING, NOT_SERVING, ...
absl::StatusOr<std::string> CheckHealth(const ConnectOptions& options, const std::string& service);

}  // namespace dtfcn::client

#endif  // DTFCN_CLIENT_LIB_CLIENT_H_

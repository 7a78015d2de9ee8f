#include "client/lib/client.h"

#include <thread>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "model/util/file_util.h"
#include "model/util/status_macros.h"

namespace dtfcn::client {
namespace {

std::chrono::system_clock::time_point DeadlineFrom(absl::Duration d) {
  return std::chrono::system_clock::now() + absl::ToChronoMilliseconds(d);
}

// Runs `call` (which makes a fresh ClientContext each time) until it is not
// UNAVAILABLE, or the attempts are spent and retry_for has passed, doubling
// the pause each time up to max_backoff.
grpc::Status WithRetry(const ConnectOptions& options, const std::function<grpc::Status()>& call) {
  const absl::Time give_up = absl::Now() + options.retry_for;
  absl::Duration pause = options.first_backoff;
  for (int attempt = 1;; ++attempt) {
    const grpc::Status status = call();
    if (status.error_code() != grpc::StatusCode::UNAVAILABLE) return status;
    if (attempt >= options.attempts && absl::Now() + pause > give_up) return status;
    std::this_thread::sleep_for(absl::ToChronoMilliseconds(pause));
    pause = std::min(pause * 2, std::max(options.max_backoff, options.first_backoff));
  }
}

// One unary call of `stub` through WithRetry; `prepare` sets up each
// attempt's fresh context (deadline, credentials).
template <class Stub, class Request, class Response, class Prepare>
grpc::Status UnaryWithRetry(const ConnectOptions& options, Stub& stub,
                            grpc::Status (Stub::*method)(grpc::ClientContext*, const Request&, Response*),
                            const Request& request, Response* response, const Prepare& prepare) {
  return WithRetry(options, [&] {
    grpc::ClientContext ctx;
    prepare(&ctx);
    return (stub.*method)(&ctx, request, response);
  });
}

}  // namespace

absl::StatusOr<std::shared_ptr<grpc::Channel>> Connect(const ConnectOptions& o) {
  if (o.target.empty()) return absl::InvalidArgumentError("no server address given");
  std::shared_ptr<grpc::ChannelCredentials> credentials;
  if (o.tls_ca.empty()) {
    if (!o.tls_cert.empty() || !o.tls_key.empty()) {
      return absl::InvalidArgumentError("a client certificate needs --tls_ca too");
    }
    credentials = grpc::InsecureChannelCredentials();
  } else {
    grpc::SslCredentialsOptions ssl;
    ASSIGN_OR_RETURN(ssl.pem_root_certs, ReadFile(o.tls_ca));
    if (!o.tls_cert.empty()) {
      ASSIGN_OR_RETURN(ssl.pem_cert_chain, ReadFile(o.tls_cert));
      ASSIGN_OR_RETURN(ssl.pem_private_key, ReadFile(o.tls_key));
    }
    credentials = grpc::SslCredentials(ssl);
  }
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(256 * 1024 * 1024);
  args.SetMaxSendMessageSize(256 * 1024 * 1024);
  return grpc::CreateCustomChannel(o.target, credentials, args);
}

absl::Status FromGrpc(const grpc::Status& status, const ConnectOptions& options, absl::string_view service) {
  if (status.ok()) return absl::OkStatus();
  std::string hint;
  if (status.error_code() == grpc::StatusCode::UNAVAILABLE &&
      !absl::StrContains(status.error_message(), "shutting down")) {  // not a service that said it is stopping
    hint = absl::StrCat(" (is ", service, " running at ", options.target, "? see --help for the address flag)");
  } else if (status.error_code() == grpc::StatusCode::UNAUTHENTICATED) {
    hint = " (pass the trainer's token with --token_file)";
  }
  return absl::Status(static_cast<absl::StatusCode>(status.error_code()), absl::StrCat(status.error_message(), hint));
}

absl::StatusOr<SegmenterClient> SegmenterClient::Create(const ConnectOptions& options) {
  ASSIGN_OR_RETURN(auto channel, Connect(options));
  SegmenterClient c;
  c.options_ = options;
  c.stub_ = v1::Segmenter::NewStub(channel);
  return c;
}

void SegmenterClient::Prepare(grpc::ClientContext* context) const {
  context->set_deadline(DeadlineFrom(options_.deadline));
}

absl::StatusOr<v1::SegmentResponse> SegmenterClient::Segment(const v1::SegmentRequest& request) const {
  v1::SegmentResponse response;
  const grpc::Status s = UnaryWithRetry(options_, *stub_, &v1::Segmenter::Stub::Segment, request, &response,
                                        [this](grpc::ClientContext* c) { Prepare(c); });
  RETURN_IF_ERROR(FromGrpc(s, options_, "dtfcn-server"));
  return response;
}

absl::StatusOr<v1::ListModelsResponse> SegmenterClient::ListModels() const {
  v1::ListModelsResponse response;
  const grpc::Status s = UnaryWithRetry(options_, *stub_, &v1::Segmenter::Stub::ListModels, v1::ListModelsRequest{},
                                        &response, [this](grpc::ClientContext* c) { Prepare(c); });
  RETURN_IF_ERROR(FromGrpc(s, options_, "dtfcn-server"));
  return response;
}

absl::StatusOr<v1::ModelCard> SegmenterClient::GetModel(const std::string& model, int64_t version) const {
  v1::GetModelRequest request;
  request.set_model(model);
  request.set_version(version);
  v1::GetModelResponse response;
  const grpc::Status s = UnaryWithRetry(options_, *stub_, &v1::Segmenter::Stub::GetModel, request, &response,
                                        [this](grpc::ClientContext* c) { Prepare(c); });
  RETURN_IF_ERROR(FromGrpc(s, options_, "dtfcn-server"));
  return response.card();
}

absl::StatusOr<std::unique_ptr<LiveSession>> LiveSession::Open(const SegmenterClient& client,
                                                                 const v1::StreamConfig& config,
                                                                 ResponseCallback on_response) {
  std::unique_ptr<LiveSession> session(new LiveSession);
  session->options_ = client.options();
  session->values_per_frame_ = config.joint_names_size() * 3;
  session->stream_ = client.stub().StreamSegment(&session->context_);
  v1::StreamSegmentRequest first;
  *first.mutable_config() = config;
  if (!session->stream_->Write(first)) {
    RETURN_IF_ERROR(FromGrpc(session->stream_->Finish(), session->options_, "dtfcn-server"));
    return absl::UnavailableError("the stream ended at once");
  }
  session->reader_ = std::thread([s = session.get(), on_response = std::move(on_response)] {
    v1::StreamSegmentResponse response;
    while (s->stream_->Read(&response)) on_response(response);
  });
  return session;
}

LiveSession::~LiveSession() {
  if (!finished_) context_.TryCancel();
  if (reader_.joinable()) reader_.join();
}

bool LiveSession::Push(const float* positions, int64_t frames) {
  v1::StreamSegmentRequest chunk;
  chunk.mutable_frames()->set_first_frame(sent_);
  chunk.mutable_frames()->mutable_positions()->Add(positions, positions + frames * values_per_frame_);
  sent_ += frames;
  return stream_->Write(chunk);
}

bool LiveSession::PushChunk(v1::FrameChunk chunk, int64_t frames) {
  v1::StreamSegmentRequest request;
  chunk.set_first_frame(sent_);
  *request.mutable_frames() = std::move(chunk);
  sent_ += frames;
  return stream_->Write(request);
}

absl::Status LiveSession::Finish() {
  finished_ = true;
  stream_->WritesDone();
  reader_.join();
  return FromGrpc(stream_->Finish(), options_, "dtfcn-server");
}

absl::StatusOr<TrainerClient> TrainerClient::Create(const ConnectOptions& options) {
  ASSIGN_OR_RETURN(auto channel, Connect(options));
  TrainerClient c;
  c.options_ = options;
  c.stub_ = v1::Trainer::NewStub(channel);
  return c;
}

void TrainerClient::Prepare(grpc::ClientContext* context, bool with_deadline) const {
  if (with_deadline) context->set_deadline(DeadlineFrom(options_.deadline));
  if (!options_.token.empty()) context->AddMetadata("authorization", "Bearer " + options_.token);
}

absl::StatusOr<v1::Job> TrainerClient::Submit(const v1::JobSpec& spec) const {
  grpc::ClientContext ctx;
  Prepare(&ctx);
  v1::SubmitJobRequest request;
  *request.mutable_spec() = spec;
  v1::Job job;
  RETURN_IF_ERROR(FromGrpc(stub_->SubmitJob(&ctx, request, &job), options_, "dtfcn-trainer"));
  return job;
}

absl::StatusOr<v1::Job> TrainerClient::Get(const std::string& id) const {
  v1::GetJobRequest request;
  request.set_id(id);
  v1::Job job;
  const grpc::Status s = UnaryWithRetry(options_, *stub_, &v1::Trainer::Stub::GetJob, request, &job,
                                        [this](grpc::ClientContext* c) { Prepare(c); });
  RETURN_IF_ERROR(FromGrpc(s, options_, "dtfcn-trainer"));
  return job;
}

absl::StatusOr<std::vector<v1::Job>> TrainerClient::List(v1::Job::State state) const {
  v1::ListJobsRequest request;
  request.set_state(state);
  v1::ListJobsResponse response;
  const grpc::Status s = UnaryWithRetry(options_, *stub_, &v1::Trainer::Stub::ListJobs, request, &response,
                                        [this](grpc::ClientContext* c) { Prepare(c); });
  RETURN_IF_ERROR(FromGrpc(s, options_, "dtfcn-trainer"));
  return std::vector<v1::Job>(response.jobs().begin(), response.jobs().end());
}

absl::StatusOr<v1::Job> TrainerClient::Cancel(const std::string& id) const {
  v1::CancelJobRequest request;
  request.set_id(id);
  v1::Job job;
  // Cancelling twice is harmless, so retrying is safe.
  const grpc::Status s = UnaryWithRetry(options_, *stub_, &v1::Trainer::Stub::CancelJob, request, &job,
                                        [this](grpc::ClientContext* c) { Prepare(c); });
  RETURN_IF_ERROR(FromGrpc(s, options_, "dtfcn-trainer"));
  return job;
}

absl::StatusOr<v1::Job> TrainerClient::Watch(const std::string& id,
                                             const std::function<void(const v1::JobEvent&)>& on_event) const {
  grpc::ClientContext ctx;
  Prepare(&ctx, /*with_deadline=*/false);  // a job may run for hours
  v1::WatchJobRequest request;
  request.set_id(id);
  auto reader = stub_->WatchJob(&ctx, request);
  v1::JobEvent event;
  v1::Job last;
  while (reader->Read(&event)) {
    last = event.job();
    on_event(event);
  }
  RETURN_IF_ERROR(FromGrpc(reader->Finish(), options_, "dtfcn-trainer"));
  return last;
}

absl::StatusOr<std::string> CheckHealth(const ConnectOptions& options, const std::string& service) {
  ASSIGN_OR_RETURN(auto channel, Connect(options));
  auto stub = grpc::health::v1::Health::NewStub(channel);
  grpc::ClientContext ctx;
  ctx.set_deadline(DeadlineFrom(absl::Seconds(5)));
  grpc::health::v1::HealthCheckRequest request;
  request.set_service(service);
  grpc::health::v1::HealthCheckResponse response;
  RETURN_IF_ERROR(FromGrpc(stub->Check(&ctx, request, &response), options, service.empty() ? "the service" : service));
  return grpc::health::v1::HealthCheckResponse::ServingStatus_Name(response.status());
}

}  // namespace dtfcn::client

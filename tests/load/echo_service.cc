#include "tests/load/echo_service.h"

#include <cstdio>
#include <deque>
#include <filesystem>
#include <memory>
#include <mutex>

#include "dtfcn/v1/segmenter.grpc.pb.h"
#include "grpcpp/grpcpp.h"
#include "model/util/allocator.h"
#include "server/common/tsan_handoff.h"

namespace dtfcn::load {
namespace {

constexpr char kLabel[] = "walk";

class EchoStream final : public grpc::ServerBidiReactor<v1::StreamSegmentRequest, v1::StreamSegmentResponse> {
 public:
  EchoStream() {
    BeforeGrpcOperation(this);  // gRPC's ordering, made visible to TSan (server/common/tsan_handoff.h)
    StartRead(&request_);
  }

  void OnReadDone(bool ok) override {
    GrpcCallbackScope callback(this);
    if (!ok) {
      std::lock_guard lock(mu_);
      input_done_ = true;
      if (!writing_) FinishOnce(grpc::Status::OK);
      return;
    }
    v1::StreamSegmentResponse response;
    if (request_.has_config()) {
      joints_ = request_.config().joint_names_size();
      response.mutable_ready()->set_model(request_.config().model());
      response.mutable_ready()->add_label_names(kLabel);
    } else {
      const int n = joints_ == 0 ? 0 : request_.frames().positions_size() / (joints_ * 3);
      v1::LabelUpdate* labels = response.mutable_labels();
      labels->set_first_frame(request_.frames().first_frame());
      labels->set_final(true);
      for (int i = 0; i < n; ++i) {
        labels->add_labels(kLabel);
        labels->add_confidences(1);
      }
    }
    {
      std::lock_guard lock(mu_);
      if (finished_) return;  // a write failed: no more reads or writes
      writes_.push_back(std::move(response));
      if (!writing_) {
        writing_ = true;
        BeforeGrpcOperation(this);
        StartWrite(&writes_.front());
      }
    }
    BeforeGrpcOperation(this);
    StartRead(&request_);  // reads come one at a time, so request_ is free again
  }

  void OnWriteDone(bool ok) override {
    GrpcCallbackScope callback(this);
    std::lock_guard lock(mu_);
    writes_.pop_front();
    if (ok && !writes_.empty()) {
      BeforeGrpcOperation(this);
      return StartWrite(&writes_.front());
    }
    writing_ = false;
    if (!ok) return FinishOnce(grpc::Status(grpc::StatusCode::CANCELLED, "write failed"));
    if (input_done_) FinishOnce(grpc::Status::OK);
  }

  void OnDone() override {
    InGrpcCallback(this);
    delete this;
  }

 private:
  void FinishOnce(const grpc::Status& status) {  // under mu_
    if (finished_) return;
    finished_ = true;
    BeforeGrpcOperation(this);
    Finish(status);
  }

  v1::StreamSegmentRequest request_;
  int joints_ = 0;
  std::mutex mu_;  // writes_ and the flags: reads and writes complete on different threads
  std::deque<v1::StreamSegmentResponse> writes_;
  bool writing_ = false, input_done_ = false, finished_ = false;
};

class EchoService final : public v1::Segmenter::CallbackService {
  grpc::ServerUnaryReactor* Segment(grpc::CallbackServerContext* context, const v1::SegmentRequest* request,
                                    v1::SegmentResponse* response) override {
    const int per_frame = request->motion().joint_names_size() * 3;
    const int frames = per_frame == 0 ? 0 : request->motion().positions_size() / per_frame;
    response->set_model(request->model());
    response->set_num_frames(frames);
    for (int i = 0; i < frames; ++i) response->add_frame_labels(kLabel);
    v1::Segment* segment = response->add_segments();
    segment->set_label(kLabel);
    segment->set_end_frame(frames);
    grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
    reactor->Finish(grpc::Status::OK);
    return reactor;
  }

  grpc::ServerBidiReactor<v1::StreamSegmentRequest, v1::StreamSegmentResponse>* StreamSegment(
      grpc::CallbackServerContext*) override {
    return new EchoStream;
  }
};

}  // namespace

int ServeEcho() {
  KeepLargeBuffersOnTheHeap();  // as dtfcn-server has, once it builds a network
  EchoService service;
  grpc::ServerBuilder builder;
  int port = 0;
  builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
  builder.SetMaxReceiveMessageSize(256 << 20);  // as dtfcn-server's default --max_message_mb
  builder.RegisterService(&service);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (server == nullptr || port == 0) return 1;
  std::printf("echo service listening on 127.0.0.1:%d, metrics on 127.0.0.1:0 (none)\n", port);
  std::fflush(stdout);
  server->Wait();
  return 0;
}

std::vector<std::string> EchoServiceArgv(const std::string& flag, int cpu) {
  std::vector<std::string> argv = {std::filesystem::read_symlink("/proc/self/exe").string(), flag};
  if (cpu >= 0) argv.insert(argv.begin(), {"/usr/bin/taskset", "-c", std::to_string(cpu)});
  return argv;
}

}  // namespace dtfcn::load

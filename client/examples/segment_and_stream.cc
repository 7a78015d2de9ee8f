// The client library from the outside: segment a file through dtfcn-server,
// then replay it as a live capture session and print segments as they close.
//   segment_and_stream FILE.bvh|FILE.c3d [HOST:PORT]
#include <algorithm>
#include <iostream>

#include "client/lib/client.h"
#include "model/io/motion_file.h"
#include "model/io/motion_proto.h"
#include "model/util/file_util.h"

namespace v1 = dtfcn::v1;

int main(int argc, char** argv) {
  if (argc < 2) {
    std::cerr << "usage: segment_and_stream FILE.bvh|FILE.c3d [HOST:PORT]\n";
    return 2;
  }
  const std::string path = argv[1];
  dtfcn::client::ConnectOptions options;
  options.target = argc > 2 ? argv[2] : "127.0.0.1:8500";
  auto client = dtfcn::client::SegmenterClient::Create(options);
  if (!client.ok()) return std::cerr << client.status() << "\n", 1;

  // 1. The whole take in one call: the file's bytes go as they are.
  v1::SegmentRequest request;
  auto bytes = dtfcn::ReadFile(path);
  absl::Status sent = bytes.ok() ? dtfcn::SetMotionFile(path, *bytes, request.mutable_motion()) : bytes.status();
  auto response = sent.ok() ? client->Segment(request) : absl::StatusOr<v1::SegmentResponse>(sent);
  if (!response.ok()) return std::cerr << response.status() << "\n", 1;
  for (const v1::Segment& s : response->segments()) {
    std::cout << "segment " << s.start_frame() << "-" << s.end_frame() << " " << s.label() << "\n";
  }

  // 2. The same take as a live session, four frames per message.
  auto motion = dtfcn::ReadMotionFile(path);
  if (!motion.ok()) return std::cerr << motion.status() << "\n", 1;
  v1::StreamConfig config;
  config.set_frame_rate(motion->frame_rate);
  for (const std::string& joint : motion->joint_names) config.add_joint_names(joint);
  auto session = dtfcn::client::LiveSession::Open(*client, config, [](const v1::StreamSegmentResponse& r) {
    if (r.has_event() && r.event().kind() == v1::SegmentEvent::CLOSE) {
      std::cout << "closed " << r.event().segment().start_frame() << "-" << r.event().segment().end_frame() << " "
                << r.event().segment().label() << "\n";
    }
  });
  if (!session.ok()) return std::cerr << session.status() << "\n", 1;
  const int64_t values_per_frame = motion->num_joints() * 3;
  for (int64_t t = 0; t < motion->num_frames; t += 4) {
    const int64_t n = std::min<int64_t>(4, motion->num_frames - t);
    if (!(*session)->Push(motion->positions.data() + t * values_per_frame, n)) break;
  }
  const absl::Status ended = (*session)->Finish();
  if (!ended.ok()) return std::cerr << ended << "\n", 1;
  return 0;
}

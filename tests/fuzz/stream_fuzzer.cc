// libFuzzer target for the client's half of a StreamSegment call: the bytes
// as a sequence of dtfcn.v1.StreamSegmentRequest messages, each behind a
// 2-byte big-endian length, handed to StreamInput as the reactor does (the
// first must configure the session against a 4-joint model at 60 Hz, which
// also checks its frame rate against the model's; later configs
// are refused by the reactor before they reach it). Every chunk is taken
// whole or refused with INVALID_ARGUMENT / RESOURCE_EXHAUSTED leaving the
// pending frames as they were.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <optional>
#include <string>
#include <vector>

#include "dtfcn/v1/segmenter.pb.h"
#include "model/io/motion.h"
#include "server/segmenter/stream_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::vector<std::string> kModelJoints = {"Hips", "Spine", "LeftUpLeg", "RightUpLeg"};
  std::optional<dtfcn::server::StreamInput> input;
  std::vector<float> pending;
  size_t at = 0;
  while (at + 2 <= size) {
    const size_t length = (size_t{data[at]} << 8) | data[at + 1];
    at += 2;
    if (length > size - at) break;
    dtfcn::v1::StreamSegmentRequest message;
    const bool parsed = message.ParseFromArray(data + at, static_cast<int>(length));
    at += length;
    if (!parsed) continue;
    if (!input.has_value()) {
      if (!message.has_config()) return 0;  // the reactor ends such a stream
      auto created = dtfcn::server::StreamInput::Create(message.config(), kModelJoints, /*model_rate=*/60,
                                                        /*max_chunk_frames=*/64);
      if (!created.ok()) {
        if (created.status().code() != absl::StatusCode::kInvalidArgument) std::abort();
        return 0;
      }
      input = *std::move(created);
      if (input->model_joints() != static_cast<int>(kModelJoints.size())) std::abort();
      continue;
    }
    if (!message.has_frames()) return 0;
    const size_t before = pending.size();
    const int64_t frames_before = input->frames_in();
    const absl::Status s = input->Accept(message.frames(), &pending);
    if (!s.ok()) {
      if (s.code() != absl::StatusCode::kInvalidArgument && s.code() != absl::StatusCode::kResourceExhausted) std::abort();
      if (pending.size() != before || input->frames_in() != frames_before) std::abort();
      return 0;
    }
    const int64_t added = input->frames_in() - frames_before;
    if (added < 0 || added > 64) std::abort();
    if (pending.size() != before + static_cast<size_t>(added) * kModelJoints.size() * 3) std::abort();
    for (size_t i = before; i < pending.size(); ++i) {
      if (!std::isfinite(pending[i]) || std::abs(pending[i]) > dtfcn::kMaxCoordinate) std::abort();
    }
  }
  return 0;
}

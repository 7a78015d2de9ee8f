// libFuzzer target for the client's half of a StreamSegment call: the bytes
// as a sequence of dtfcn.v1.StreamSegmentRequest messages, each behind a
// 2-byte big-endian length, handed to PerformerRigs, StreamInput and
// CaptureInput as the reactor does (the first must configure the session,
// one performer or several, each against a 4-joint model at 60 Hz, which
// also checks its frame rate against the model's; later configs are
// refused by the reactor before they reach it). Every chunk is taken whole
// or refused with INVALID_ARGUMENT / RESOURCE_EXHAUSTED leaving every
// performer's pending frames as they were.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <optional>
#include <string>
#include <vector>

#include "dtfcn/v1/segmenter.pb.h"
#include "model/io/motion.h"
#include "server/segmenter/capture_input.h"
#include "server/segmenter/stream_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::vector<std::string> kModelJoints = {"Hips", "Spine", "LeftUpLeg", "RightUpLeg"};
  std::optional<dtfcn::server::CaptureInput> input;
  std::vector<dtfcn::server::PerformerBuffer> buffers;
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
      auto rigs = dtfcn::server::PerformerRigs(message.config(), /*max_performers=*/8);
      if (!rigs.ok()) {
        if (rigs.status().code() != absl::StatusCode::kInvalidArgument &&
            rigs.status().code() != absl::StatusCode::kResourceExhausted) {
          std::abort();
        }
        return 0;
      }
      if (rigs->empty() || rigs->size() > 8) std::abort();
      std::vector<dtfcn::server::StreamInput> performers;
      std::vector<std::string> names;
      for (const dtfcn::server::PerformerRig& rig : *rigs) {
        auto created = dtfcn::server::StreamInput::Create(rig.rig, kModelJoints, /*model_rate=*/60, "", false,
                                                          rig.field);
        if (!created.ok()) {
          if (created.status().code() != absl::StatusCode::kInvalidArgument) std::abort();
          return 0;
        }
        if (created->model_joints() != static_cast<int>(kModelJoints.size())) std::abort();
        performers.push_back(*std::move(created));
        names.push_back(rig.name);
      }
      input.emplace(std::move(performers), std::move(names), /*max_chunk_frames=*/64);
      buffers.resize(rigs->size());
      continue;
    }
    if (!message.has_frames()) return 0;
    std::vector<size_t> before;
    std::vector<int64_t> mapped_before;
    for (const auto& b : buffers) {
      before.push_back(b.pending.size());
      mapped_before.push_back(b.frames.frames());
    }
    const int64_t frames_before = input->frames_in();
    const absl::Status s = input->Accept(message.frames(), &buffers);
    if (!s.ok()) {
      if (s.code() != absl::StatusCode::kInvalidArgument && s.code() != absl::StatusCode::kResourceExhausted) std::abort();
      if (input->frames_in() != frames_before) std::abort();
      for (size_t p = 0; p < buffers.size(); ++p) {
        if (buffers[p].pending.size() != before[p] || buffers[p].frames.frames() != mapped_before[p]) std::abort();
      }
      return 0;
    }
    const int64_t added = input->frames_in() - frames_before;
    if (added < 0 || added > 64) std::abort();
    for (size_t p = 0; p < buffers.size(); ++p) {
      const int64_t performer_frames = buffers[p].frames.frames() - mapped_before[p];
      if (performer_frames < 0 || performer_frames > added) std::abort();
      if (buffers[p].pending.size() != before[p] + static_cast<size_t>(performer_frames) * kModelJoints.size() * 3) {
        std::abort();
      }
      // A performer's frames map to stream frames of this chunk, increasing.
      int64_t last = -1;
      for (int64_t f = mapped_before[p]; f < buffers[p].frames.frames(); ++f) {
        const int64_t stream = buffers[p].frames.ToStream(f);
        if (stream <= last || stream < frames_before || stream >= input->frames_in()) std::abort();
        last = stream;
      }
      for (size_t i = before[p]; i < buffers[p].pending.size(); ++i) {
        if (!std::isfinite(buffers[p].pending[i]) || std::abs(buffers[p].pending[i]) > dtfcn::kMaxCoordinate) {
          std::abort();
        }
      }
    }
  }
  return 0;
}

// CaptureInput, FrameMap and PerformerRigs: a multi-performer chunk is
// checked whole and split into each performer's frames, which map back to
// the stream's frame numbers; errors name the frame, performer and joint.
#include "server/segmenter/capture_input.h"

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "tests/unit/status_testing.h"

namespace dtfcn::server {
namespace {

const std::vector<std::string> kJoints = {"Hips", "Spine"};

v1::StreamConfig TwoPerformers() {
  v1::StreamConfig config;
  config.set_model("walker");
  config.set_frame_rate(60);
  for (const char* name : {"a", "b"}) {
    v1::StreamPerformer* p = config.add_performers();
    p->set_name(name);
    // "b" also has a joint the model does not use: its own layout on the wire.
    for (const std::string& j : kJoints) p->add_joint_names(j);
    if (std::string(name) == "b") p->add_joint_names("Head");
  }
  return config;
}

CaptureInput Create(const v1::StreamConfig& config) {
  auto rigs = PerformerRigs(config, 8);
  EXPECT_OK(rigs);
  std::vector<StreamInput> inputs;
  std::vector<std::string> names;
  for (const PerformerRig& rig : *rigs) {
    auto input = StreamInput::Create(rig.rig, kJoints, 60, "", false, rig.field);
    EXPECT_OK(input);
    inputs.push_back(*std::move(input));
    names.push_back(rig.name);
  }
  return CaptureInput(std::move(inputs), std::move(names), 64);
}

// Frame t of performer p: every value 100 t + 10 p + joint.
void AddFrame(v1::FrameChunk* chunk, int64_t t, int p, int joints) {
  for (int j = 0; j < joints; ++j) {
    for (int axis = 0; axis < 3; ++axis) chunk->add_positions(static_cast<float>(100 * t + 10 * p + j));
  }
}

TEST(FrameMapTest, MapsAPerformersFramesToTheStreamsAcrossAbsences) {
  FrameMap map;
  for (int64_t t : {0, 1, 2, 5, 6, 9}) map.Add(t);
  EXPECT_EQ(map.frames(), 6);
  EXPECT_EQ(map.ToStream(0), 0);
  EXPECT_EQ(map.ToStream(3), 5);
  EXPECT_EQ(map.ToStream(5), 9);
  std::vector<std::vector<int64_t>> runs;
  map.ForEachRun(1, 5, [&](int64_t offset, int64_t stream, int64_t n) { runs.push_back({offset, stream, n}); });
  EXPECT_EQ(runs, (std::vector<std::vector<int64_t>>{{0, 1, 2}, {2, 5, 2}, {4, 9, 1}}));
  map.DropBefore(4);
  EXPECT_EQ(map.ToStream(4), 6) << "the run holding frame 4 stays";
  EXPECT_EQ(map.ToStream(5), 9);
}

TEST(CaptureInputTest, SplitsAChunkIntoThePerformersFramesWithTheirStreamFrames) {
  CaptureInput input = Create(TwoPerformers());
  std::vector<PerformerBuffer> buffers(2);
  v1::FrameChunk chunk;
  chunk.set_first_frame(0);
  // Frame 0: both; frame 1: only b; frame 2: only a.
  for (bool absent : {false, false, true, false, false, true}) chunk.add_absent(absent);
  AddFrame(&chunk, 0, 0, 2);
  AddFrame(&chunk, 0, 1, 3);
  AddFrame(&chunk, 1, 1, 3);
  AddFrame(&chunk, 2, 0, 2);
  ASSERT_OK(input.Accept(chunk, &buffers));
  EXPECT_EQ(input.frames_in(), 3);
  ASSERT_EQ(buffers[0].frames.frames(), 2);
  EXPECT_EQ(buffers[0].frames.ToStream(1), 2);
  ASSERT_EQ(buffers[1].frames.frames(), 2);
  EXPECT_EQ(buffers[1].frames.ToStream(1), 1);
  // In the model's joint order, b's Head left out.
  EXPECT_EQ(buffers[0].pending, (std::vector<float>{0, 0, 0, 1, 1, 1, 200, 200, 200, 201, 201, 201}));
  EXPECT_EQ(buffers[1].pending, (std::vector<float>{10, 10, 10, 11, 11, 11, 110, 110, 110, 111, 111, 111}));
  // Without absent marks every performer is in every frame.
  v1::FrameChunk all;
  all.set_first_frame(3);
  AddFrame(&all, 3, 0, 2);
  AddFrame(&all, 3, 1, 3);
  ASSERT_OK(input.Accept(all, &buffers));
  EXPECT_EQ(buffers[0].frames.ToStream(2), 3);
  EXPECT_EQ(buffers[1].frames.ToStream(2), 3);
}

TEST(CaptureInputTest, ABadChunkNamesWhatIsWrongAndAddsNothing) {
  CaptureInput input = Create(TwoPerformers());
  std::vector<PerformerBuffer> buffers(2);
  auto refused = [&](const v1::FrameChunk& chunk) {
    const absl::Status s = input.Accept(chunk, &buffers);
    EXPECT_TRUE(buffers[0].pending.empty() && buffers[1].pending.empty());
    EXPECT_EQ(buffers[0].frames.frames() + buffers[1].frames.frames(), 0);
    EXPECT_EQ(input.frames_in(), 0);
    return std::string(s.message());
  };
  v1::FrameChunk ragged;
  AddFrame(&ragged, 0, 0, 2);
  EXPECT_EQ(refused(ragged), "chunk has 6 values, not a multiple of 5 joints x 3");
  v1::FrameChunk odd_marks = ragged;
  odd_marks.add_absent(false);
  EXPECT_EQ(refused(odd_marks), "chunk.absent has 1 marks, not a multiple of the stream's 2 performer(s)");
  v1::FrameChunk wrong_count = ragged;
  wrong_count.add_absent(false);
  wrong_count.add_absent(false);
  EXPECT_EQ(refused(wrong_count), "chunk has 6 values, but its 1 frame(s) hold 5 joints of present performers x 3 (chunk.absent)");
  v1::FrameChunk nan;
  nan.add_absent(true);
  nan.add_absent(false);
  AddFrame(&nan, 0, 1, 3);
  nan.set_positions(7, std::numeric_limits<float>::quiet_NaN());
  EXPECT_EQ(refused(nan), "non-finite position in frame 0, joint 2 of performer 1 (b)");
  v1::FrameChunk late;
  late.set_first_frame(4);
  EXPECT_EQ(refused(late), "chunk starts at frame 4, expected frame 0 (frames must arrive in order, once)");
}

TEST(PerformerRigsTest, ResolvesEachPerformersRigAndModel) {
  v1::StreamConfig config = TwoPerformers();
  config.mutable_performers(1)->set_model("runner");
  config.mutable_performers(1)->set_version(3);
  auto rigs = PerformerRigs(config, 8);
  ASSERT_OK(rigs);
  ASSERT_EQ(rigs->size(), 2u);
  EXPECT_EQ((*rigs)[0].model, "walker");
  EXPECT_EQ((*rigs)[1].model, "runner");
  EXPECT_EQ((*rigs)[1].version, 3);
  EXPECT_EQ((*rigs)[1].field, "config.performers[1] (b)");
  EXPECT_EQ((*rigs)[1].rig.joint_names_size(), 3);
  EXPECT_EQ((*rigs)[1].rig.frame_rate(), 60);
  EXPECT_EQ(PerformerRigs(config, 1).status().code(), absl::StatusCode::kResourceExhausted);
  config.mutable_performers(0)->clear_name();
  EXPECT_EQ(PerformerRigs(config, 8).status().message(), "config.performers[0].name is empty");
  // A one-performer config is itself.
  v1::StreamConfig single;
  single.set_model("walker");
  single.add_joint_names("Hips");
  auto one = PerformerRigs(single, 8);
  ASSERT_OK(one);
  ASSERT_EQ(one->size(), 1u);
  EXPECT_EQ((*one)[0].field, "config");
  EXPECT_EQ((*one)[0].rig.joint_names_size(), 1);
}

}  // namespace
}  // namespace dtfcn::server

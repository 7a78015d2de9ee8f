// Streaming labels must equal offline segmentation of the whole take: same
// argmax, probabilities within 1e-4, for any chunking, rate and batching.
#include "model/stream/stream_engine.h"

#include <torch/torch.h>

#include <random>

#include "gtest/gtest.h"
#include "model/io/kinematics.h"
#include "model/package/servable.h"
#include "model/util/random.h"
#include "tests/unit/status_testing.h"
#include "tests/unit/test_models.h"

namespace dtfcn {
namespace {

// One batched engine step; a step that fails fails the test.
void Step(std::span<StreamSession* const> sessions) {
  const absl::Status status = AdvanceSessions(sessions);
  ASSERT_TRUE(status.ok()) << status;
}

ModelBundle Bundle(int kernel_width, double model_rate, int channels = 16) {
  return testing::TinyCmuModel({.kernel_width = kernel_width, .channels = channels, .num_labels = 4,
                                .frame_rate = model_rate, .seed = static_cast<uint64_t>(kernel_width * 7 + 1)});
}

Motion Take(int64_t frames) {
  auto motion = ReadMotionFromBvhFile(DTFCN_CMU_BVH("01_01.bvh"));
  EXPECT_OK(motion);
  Motion m = *motion;
  m.num_frames = std::min<int64_t>(frames, m.num_frames);
  m.positions.resize(static_cast<size_t>(m.num_frames) * m.num_joints() * 3);
  return m;
}

struct Streamed {
  std::vector<int> labels;
  std::vector<float> probabilities, novelty;
  std::vector<char> unknown;
};

// Feeds the take in random chunk sizes, advancing after each chunk.
Streamed Stream(const std::shared_ptr<const StreamingModel>& model, const Motion& m, uint64_t seed) {
  StreamSession session(model, m.frame_rate);
  Rng rng(seed);
  Streamed out;
  const int64_t per_frame = int64_t{m.num_joints()} * 3;
  int64_t sent = 0;
  auto drain = [&] {
    std::vector<int> labels;
    std::vector<float> conf, probs, novelty;
    std::vector<char> unknown;
    const int64_t first = session.TakeFinal(&labels, &conf, &probs, &novelty, &unknown);
    EXPECT_EQ(first, static_cast<int64_t>(out.labels.size())) << "final frames arrive in order, once";
    out.labels.insert(out.labels.end(), labels.begin(), labels.end());
    out.probabilities.insert(out.probabilities.end(), probs.begin(), probs.end());
    out.novelty.insert(out.novelty.end(), novelty.begin(), novelty.end());
    out.unknown.insert(out.unknown.end(), unknown.begin(), unknown.end());
  };
  while (sent < m.num_frames) {
    const int64_t n = std::min<int64_t>(rng.UniformInt(1, 97), m.num_frames - sent);
    session.Push(std::span<const float>(m.positions.data() + sent * per_frame, static_cast<size_t>(n * per_frame)));
    sent += n;
    StreamSession* s = &session;
    Step(std::span<StreamSession* const>(&s, 1));
    drain();
  }
  session.Finish();
  StreamSession* s = &session;
  Step(std::span<StreamSession* const>(&s, 1));
  drain();
  EXPECT_TRUE(session.done());
  return out;
}

// A Servable of the same weights (Servable::Create takes the bundle).
std::unique_ptr<Servable> OfflineServable(const ModelBundle& bundle) {
  ModelBundle copy;
  copy.card = bundle.card;
  copy.stats = bundle.stats;
  copy.network = *CreateNetwork(copy.card.architecture());
  {
    torch::NoGradGuard g;
    auto src = bundle.network->module()->parameters();
    auto dst = copy.network->module()->parameters();
    for (size_t i = 0; i < src.size(); ++i) dst[i].copy_(src[i]);
  }
  auto servable = Servable::Create(std::move(copy));
  EXPECT_OK(servable);
  return std::move(*servable);
}

void ExpectEqualsOffline(const ModelBundle& bundle_for_servable, const std::shared_ptr<const StreamingModel>& model,
                         const Motion& m, uint64_t seed) {
  const Streamed streamed = Stream(model, m, seed);
  std::unique_ptr<Servable> servable = OfflineServable(bundle_for_servable);
  auto offline = servable->Segment(m, true);
  ASSERT_OK(offline);
  ASSERT_EQ(streamed.labels.size(), offline->labels.size());
  ASSERT_EQ(streamed.probabilities.size(), offline->probabilities.size());
  double worst = 0;
  for (size_t i = 0; i < streamed.probabilities.size(); ++i) {
    worst = std::max(worst, std::abs(double{streamed.probabilities[i]} - offline->probabilities[i]));
  }
  EXPECT_LT(worst, 1e-4);
  int differing = 0;
  for (size_t t = 0; t < streamed.labels.size(); ++t) differing += streamed.labels[t] != offline->labels[t];
  EXPECT_EQ(differing, 0);
  // Novelty: the same scores (to float rounding) and exactly the same unknown frames.
  ASSERT_EQ(streamed.novelty.size(), offline->novelty.size());
  ASSERT_EQ(streamed.unknown, offline->unknown);
  for (size_t t = 0; t < streamed.novelty.size(); ++t) {
    ASSERT_NEAR(streamed.novelty[t], offline->novelty[t], 1e-3 * (1 + std::abs(offline->novelty[t]))) << "frame " << t;
  }
}

TEST(StreamEngineTest, EqualsOfflineAtTheModelRate) {
  ModelBundle bundle = Bundle(3, 120);
  auto model = StreamingModel::Create(bundle);
  ASSERT_OK(model);
  EXPECT_EQ((*model)->lookahead_frames(), 121);
  ExpectEqualsOffline(bundle, *model, Take(900), 1);
}

TEST(StreamEngineTest, ACalibratedModelStreamsTheCalibratedProbabilitiesOfSegment) {
  ModelBundle bundle = Bundle(3, 120);
  bundle.card.mutable_cross_validation()->mutable_calibration()->set_temperature(0.5);
  auto model = StreamingModel::Create(bundle);
  ASSERT_OK(model);
  EXPECT_EQ((*model)->temperature(), 0.5);
  ExpectEqualsOffline(bundle, *model, Take(600), 4);  // both sides divide by 0.5, or they differ
  ModelBundle plain = Bundle(3, 120);
  const Streamed a = Stream(*model, Take(600), 4), b = Stream(*StreamingModel::Create(plain), Take(600), 4);
  double largest = 0;
  for (size_t i = 0; i < a.probabilities.size(); ++i) {
    largest = std::max(largest, std::abs(double{a.probabilities[i]} - b.probabilities[i]));
  }
  EXPECT_GT(largest, 1e-3) << "the temperature is not applied";
}

// A version with a novelty model: streams score and flag frames exactly as
// Segment does, at the model's rate and through the resampler; either side
// can be told not to.
TEST(StreamEngineTest, UnknownFramesAndNoveltyScoresEqualSegment) {
  for (const double rate : {120.0, 60.0}) {
    ModelBundle bundle = Bundle(3, rate);
    testing::AddNoveltyModel(&bundle, 0.5);
    auto model = StreamingModel::Create(bundle);
    ASSERT_OK(model);
    ASSERT_NE((*model)->novelty(), nullptr);
    EXPECT_EQ((*model)->novelty()->min_frames, MinUnknownFrames(rate));
    const Motion m = Take(900);
    ExpectEqualsOffline(bundle, *model, m, 5);
    std::unique_ptr<Servable> servable = OfflineServable(bundle);
    ASSERT_TRUE(servable->flags_unknown());
    auto flagged = servable->Segment(m, false);
    ASSERT_OK(flagged);
    const int64_t unknown = std::count(flagged->unknown.begin(), flagged->unknown.end(), 1);
    EXPECT_GT(unknown, 50) << "half of the frames score above the threshold: long runs of them are unknown";
    EXPECT_LT(unknown, m.num_frames - 50);
    EXPECT_FLOAT_EQ(flagged->novelty_threshold, (*model)->novelty()->threshold);
    auto off = servable->Segment(m, false, nullptr, /*flag_unknown=*/false);
    ASSERT_OK(off);
    EXPECT_TRUE(off->novelty.empty() && off->unknown.empty());
    EXPECT_EQ(off->labels, flagged->labels) << "flagging leaves the model's own labels alone";
    StreamSession unflagged(*model, m.frame_rate, /*flag_unknown=*/false);
    EXPECT_FALSE(unflagged.flags_unknown());
  }
  ModelBundle plain = Bundle(3, 120);
  auto model = StreamingModel::Create(plain);
  ASSERT_OK(model);
  EXPECT_EQ((*model)->novelty(), nullptr) << "a card without a novelty model flags nothing";
  EXPECT_FALSE(StreamSession(*model, 120).flags_unknown());
}

TEST(StreamEngineTest, EqualsOfflineWhenResampling) {
  ModelBundle bundle = Bundle(3, 60);  // 120 Hz in, 60 Hz model
  auto model = StreamingModel::Create(bundle);
  ASSERT_OK(model);
  ExpectEqualsOffline(bundle, *model, Take(1001), 2);
  Motion slow = ResampleMotion(Take(1200), 50);  // 50 Hz in, upsampled to 60 Hz
  ExpectEqualsOffline(bundle, *model, slow, 3);
}

TEST(StreamEngineTest, EqualsOfflineForEvenKernelsAndShortTakes) {
  ModelBundle bundle = Bundle(2, 120);
  auto model = StreamingModel::Create(bundle);
  ASSERT_OK(model);
  ExpectEqualsOffline(bundle, *model, Take(300), 4);
  ExpectEqualsOffline(bundle, *model, Take(5), 5);  // shorter than the lookahead
  ExpectEqualsOffline(bundle, *model, Take(1), 6);
}

TEST(StreamEngineTest, BatchedSessionsEqualSeparateOnes) {
  ModelBundle bundle = Bundle(3, 60);
  auto model = StreamingModel::Create(bundle);
  ASSERT_OK(model);
  const Motion a = Take(700), b = Take(450);
  StreamSession sa(*model, a.frame_rate), sb(*model, b.frame_rate);
  const int64_t per_frame = 31 * 3;
  std::vector<int> la, lb, tmp;
  std::vector<float> conf;
  for (int64_t t = 0; t < 700; t += 10) {
    sa.Push(std::span<const float>(a.positions.data() + t * per_frame, 10 * per_frame));
    if (t < 450) sb.Push(std::span<const float>(b.positions.data() + t * per_frame, 10 * per_frame));
    if (t + 10 == 450) sb.Finish();
    StreamSession* both[] = {&sa, &sb};
    Step(both);
    sa.TakeFinal(&tmp, &conf);
    la.insert(la.end(), tmp.begin(), tmp.end());
    sb.TakeFinal(&tmp, &conf);
    lb.insert(lb.end(), tmp.begin(), tmp.end());
  }
  sa.Finish();
  StreamSession* both[] = {&sa, &sb};
  Step(both);
  sa.TakeFinal(&tmp, &conf);
  la.insert(la.end(), tmp.begin(), tmp.end());
  EXPECT_EQ(la, Stream(*model, a, 9).labels);
  EXPECT_EQ(lb, Stream(*model, b, 10).labels);
}

TEST(StreamEngineTest, LabelsAreFinalAfterTheLookaheadAndMemoryStaysBounded) {
  ModelBundle bundle = Bundle(3, 120);
  auto model = StreamingModel::Create(bundle);
  ASSERT_OK(model);
  const Motion m = Take(2752);
  StreamSession session(*model, m.frame_rate);
  const int64_t per_frame = 31 * 3;
  int64_t most = 0;
  for (int64_t t = 0; t < m.num_frames; ++t) {
    session.Push(std::span<const float>(m.positions.data() + t * per_frame, per_frame));
    StreamSession* s = &session;
    Step(std::span<StreamSession* const>(&s, 1));
    // Frame t - lookahead is final as soon as frame t has arrived.
    EXPECT_EQ(session.frames_final(), std::max<int64_t>(0, t + 1 - 121)) << "after frame " << t;
    std::vector<int> labels;
    std::vector<float> conf;
    session.TakeFinal(&labels, &conf);
    if (t > 1000) most = std::max(most, session.buffered_floats());
  }
  // Buffers hold about a receptive field of columns, however long the session.
  EXPECT_LT(most, 3 * (243 * 16 + 243 * 93));
}

// The layer buffers' room is taken when the session is made and never
// grows in a step: a long stream in chunks of 1 to 64 frames, at the model's
// rate and at a quarter of it. (The flush at the end pushes a lookahead of
// padding through at once and may grow them, once.)
TEST(StreamEngineTest, LayerBuffersAreReservedWhenTheSessionIsMadeAndNeverGrow) {
  ModelBundle bundle = Bundle(3, 120);
  auto model = StreamingModel::Create(bundle);
  ASSERT_OK(model);
  const Motion m = Take(2752);
  const int64_t per_frame = 31 * 3;
  for (const double rate : {m.frame_rate, m.frame_rate / 4}) {
    StreamSession session(*model, rate);
    const int64_t reserved = session.reserved_floats();
    EXPECT_GT(reserved, 0);
    std::mt19937 rng(7);
    for (int64_t sent = 0; sent < m.num_frames;) {
      const int64_t n = std::min<int64_t>(std::uniform_int_distribution<int64_t>(1, 64)(rng), m.num_frames - sent);
      session.Push(std::span<const float>(m.positions.data() + sent * per_frame, n * per_frame));
      sent += n;
      StreamSession* s = &session;
      Step(std::span<StreamSession* const>(&s, 1));
      std::vector<int> labels;
      std::vector<float> conf;
      session.TakeFinal(&labels, &conf);
      ASSERT_EQ(session.reserved_floats(), reserved)
          << "a step grew the buffers at frame " << sent << ", rate " << rate;
    }
  }
}

// StepBound::kOneSlice: a step computes at most a slice's columns per layer,
// so the flush at a stream's end (a lookahead of padding in every layer at
// once) takes several steps, each no larger than a streaming one; the labels
// are those of an unbounded stream, and so of offline segmentation.
TEST(StreamEngineTest, BoundedStepsSpreadTheFlushAtTheEndAndGiveTheSameLabels) {
  ModelBundle bundle = Bundle(3, 120);
  auto model = StreamingModel::Create(bundle);
  ASSERT_OK(model);
  const Motion m = Take(700);
  const int64_t per_frame = 31 * 3, slice = 8;
  StreamSession session(*model, m.frame_rate, true, slice);
  StreamSession* s = &session;
  std::vector<int> streamed, labels;
  std::vector<float> conf;
  int64_t largest_gain = 0;
  auto bounded_step = [&] {
    const int64_t before = session.frames_final();
    ASSERT_OK(AdvanceSessions(std::span<StreamSession* const>(&s, 1), StepBound::kOneSlice));
    largest_gain = std::max(largest_gain, session.frames_final() - before);
    session.TakeFinal(&labels, &conf);
    streamed.insert(streamed.end(), labels.begin(), labels.end());
  };
  std::mt19937 rng(5);
  for (int64_t sent = 0; sent < m.num_frames;) {
    const int64_t n = std::min<int64_t>(std::uniform_int_distribution<int64_t>(1, slice)(rng), m.num_frames - sent);
    session.Push(std::span<const float>(m.positions.data() + sent * per_frame, n * per_frame));
    sent += n;
    bounded_step();
    ASSERT_FALSE(session.has_ready_columns()) << "a slice's frames are computed in their own step, at frame " << sent;
  }
  session.Finish();
  EXPECT_TRUE(session.has_ready_columns());
  int flush_steps = 0;
  while (session.has_ready_columns() && flush_steps < 1000) {
    bounded_step();
    ++flush_steps;
  }
  EXPECT_TRUE(session.done());
  // 121 frames of lookahead, at most kFlushColumnsPerStep columns a step.
  EXPECT_GE(flush_steps, 121 / kFlushColumnsPerStep);
  EXPECT_LE(largest_gain, std::max(slice + 1, kFlushColumnsPerStep));
  std::unique_ptr<Servable> servable = OfflineServable(bundle);
  auto offline = servable->Segment(m, true);
  ASSERT_OK(offline);
  EXPECT_EQ(streamed, offline->labels);

  // Unbounded, one step after Finish() flushes everything.
  StreamSession whole(*model, m.frame_rate, true, slice);
  whole.Push(std::span<const float>(m.positions.data(), m.num_frames * per_frame));
  whole.Finish();
  StreamSession* w = &whole;
  Step(std::span<StreamSession* const>(&w, 1));
  EXPECT_FALSE(whole.has_ready_columns());
  EXPECT_EQ(whole.frames_final(), m.num_frames);
}

TEST(StreamEngineTest, ProvisionalLabelsAreOfflineLabelsOfTheTakeSoFar) {
  ModelBundle bundle = Bundle(3, 60);  // 120 Hz in, 60 Hz model: resampling at the cut too
  testing::AddNoveltyModel(&bundle, 0.5);  // and unknown frames
  auto model = StreamingModel::Create(bundle);
  ASSERT_OK(model);
  std::unique_ptr<Servable> servable = OfflineServable(bundle);
  const Motion m = Take(900);
  const int64_t per_frame = 31 * 3;
  StreamSession session(*model, m.frame_rate);
  std::vector<int> final_labels, labels;
  std::vector<float> conf;
  int checked = 0;
  for (int64_t sent = 0; sent < m.num_frames;) {
    const int64_t n = std::min<int64_t>(37, m.num_frames - sent);
    session.Push(std::span<const float>(m.positions.data() + sent * per_frame, n * per_frame));
    sent += n;
    StreamSession* s = &session;
    Step(std::span<StreamSession* const>(&s, 1));
    session.TakeFinal(&labels, &conf);
    final_labels.insert(final_labels.end(), labels.begin(), labels.end());
    if (sent == m.num_frames) break;
    std::vector<float> provisional_conf, provisional_novelty;
    std::vector<char> provisional_unknown;
    const absl::StatusOr<int64_t> provisional_first =
        session.Provisional(&labels, &provisional_conf, &provisional_novelty, &provisional_unknown);
    ASSERT_OK(provisional_first);
    const int64_t first = *provisional_first;
    ASSERT_EQ(first, session.frames_final());
    ASSERT_EQ(first + static_cast<int64_t>(labels.size()), sent) << "every frame not final yet has a label";
    auto offline = servable->Segment(Take(sent), false);
    ASSERT_OK(offline);
    ASSERT_EQ(provisional_unknown.size(), labels.size());
    for (size_t i = 0; i < labels.size(); ++i) {
      ASSERT_EQ(labels[i], offline->labels[first + i]) << "frame " << first + i << " after " << sent << " frames";
      ASSERT_NEAR(provisional_conf[i], offline->confidence[first + i], 1e-4);
      ASSERT_EQ(provisional_unknown[i], offline->unknown[first + i]) << "frame " << first + i;
    }
    ++checked;
  }
  EXPECT_GT(checked, 20);
  session.Finish();
  StreamSession* s = &session;
  Step(std::span<StreamSession* const>(&s, 1));
  session.TakeFinal(&labels, &conf);
  final_labels.insert(final_labels.end(), labels.begin(), labels.end());
  EXPECT_EQ(final_labels, Stream(*model, m, 11).labels) << "asking for provisional labels changes nothing final";
}

// A DTFCN with a lookahead budget L (0 = causal): at the model's rate, frame
// t's label is final as soon as frame t + L has arrived, never later, and the
// labels equal offline segmentation, for any chunking.
TEST(StreamEngineTest, LabelsOfEveryLookaheadBudgetAreFinalLFramesLate) {
  const Motion m = Take(600);
  for (const int64_t budget : {0, 7, 30}) {
    SCOPED_TRACE(budget);
    // At the take's own rate: no resampling, so no frame waits for a neighbour.
    const ModelBundle bundle = testing::TinyCmuModel(
        {.channels = 8, .num_labels = 4, .frame_rate = m.frame_rate, .max_lookahead_frames = budget});
    ASSERT_EQ(bundle.card.architecture().lookahead_frames(), budget);
    ASSERT_EQ(bundle.card.architecture().receptive_field_frames(), 243);
    auto model = StreamingModel::Create(bundle);
    ASSERT_OK(model);
    StreamSession session(*model, m.frame_rate);
    const int64_t per_frame = int64_t{m.num_joints()} * 3;
    std::vector<int> labels, all;
    std::vector<float> conf;
    for (int64_t t = 0; t < m.num_frames; ++t) {
      session.Push(std::span<const float>(m.positions.data() + t * per_frame, static_cast<size_t>(per_frame)));
      StreamSession* s = &session;
      ASSERT_OK(AdvanceSessions(std::span<StreamSession* const>(&s, 1)));
      session.TakeFinal(&labels, &conf);
      ASSERT_EQ(session.frames_final(), std::max<int64_t>(0, t + 1 - budget)) << "after frame " << t;
      all.insert(all.end(), labels.begin(), labels.end());
    }
    session.Finish();
    StreamSession* s = &session;
    ASSERT_OK(AdvanceSessions(std::span<StreamSession* const>(&s, 1)));
    session.TakeFinal(&labels, &conf);
    all.insert(all.end(), labels.begin(), labels.end());
    auto offline = OfflineServable(bundle)->Segment(m, false);
    ASSERT_OK(offline);
    EXPECT_EQ(all, offline->labels);
    ExpectEqualsOffline(bundle, *model, m, 5 + budget);
  }
}

// Through the resampler (50 Hz in, 60 Hz model) a budgeted model stays exact,
// and a label is final at most one input frame later than the budget says.
TEST(StreamEngineTest, BudgetedModelThroughTheResampler) {
  const ModelBundle bundle =
      testing::TinyCmuModel({.channels = 8, .num_labels = 4, .frame_rate = 60, .max_lookahead_frames = 30});
  auto model = StreamingModel::Create(bundle);
  ASSERT_OK(model);
  const Motion slow = ResampleMotion(Take(1200), 50);
  ExpectEqualsOffline(bundle, *model, slow, 21);
  StreamSession session(*model, slow.frame_rate);
  const int64_t per_frame = int64_t{slow.num_joints()} * 3;
  const int64_t budget_in_input_frames = 25;  // 30 model frames at 60 Hz = 0.5 s = 25 frames at 50 Hz
  int64_t latest = 0;
  for (int64_t t = 0; t < slow.num_frames; ++t) {
    session.Push(std::span<const float>(slow.positions.data() + t * per_frame, static_cast<size_t>(per_frame)));
    StreamSession* s = &session;
    ASSERT_OK(AdvanceSessions(std::span<StreamSession* const>(&s, 1)));
    std::vector<int> labels;
    std::vector<float> conf;
    session.TakeFinal(&labels, &conf);
    if (t > 100) latest = std::max(latest, t + 1 - session.frames_final());
  }
  EXPECT_GE(latest, budget_in_input_frames);
  EXPECT_LE(latest, budget_in_input_frames + 1);
}

// A label at delay D is the offline label of the take cut off D frames
// after its frame (final from the lookahead on), for every D in one pass.
TEST(StreamEngineTest, LabelsAtDelaysAreLabelsOfTheTakeSoFar) {
  const Motion m = Take(400);
  ModelBundle bundle = testing::TinyCmuModel({.channels = 16, .num_labels = 4, .frame_rate = m.frame_rate});
  ASSERT_EQ(bundle.card.architecture().lookahead_frames(), 121);
  {
    // Untrained weights give one label everywhere; wider ones make labels change over the take.
    torch::NoGradGuard no_grad;
    torch::manual_seed(22);
    for (torch::Tensor& p : bundle.network->module()->parameters()) p.normal_(0, 1);
  }
  auto model = StreamingModel::Create(bundle);
  ASSERT_OK(model);
  const std::vector<int64_t> delays = {0, 30, 121, 150};
  auto at_delays = LabelsAtDelays(*model, m, delays);
  ASSERT_OK(at_delays);
  ASSERT_EQ(at_delays->size(), delays.size());
  std::unique_ptr<Servable> servable = OfflineServable(bundle);
  auto whole = servable->Segment(m, false);
  ASSERT_OK(whole);
  for (size_t i = 0; i < delays.size(); ++i) {
    ASSERT_EQ((*at_delays)[i].size(), 400u);
    for (const int64_t t : {0, 1, 57, 200, 383, 390, 399}) {
      auto cut = servable->Segment(Take(std::min<int64_t>(400, t + delays[i] + 1)), false);
      ASSERT_OK(cut);
      EXPECT_EQ((*at_delays)[i][t], cut->labels[t]) << "frame " << t << " at delay " << delays[i];
    }
    if (delays[i] >= 121) {
      EXPECT_EQ((*at_delays)[i], whole->labels) << "final from the lookahead on";
    }
  }
  int changed = 0;
  for (size_t t = 0; t < 400; ++t) changed += (*at_delays)[0][t] != whole->labels[t];
  EXPECT_GT(changed, 0) << "labels at no delay must differ somewhere from the final ones, or the test proves nothing";
  EXPECT_EQ(LabelsAtDelays(*model, m, std::vector<int64_t>{-1}).status().code(), absl::StatusCode::kInvalidArgument);
}

// The registry says which architectures stream; the engine runs those and refuses the others by name.
TEST(StreamEngineTest, StreamsWhatTheRegistrySaysStreams) {
  for (const Architecture& arch : Architectures()) {
    SCOPED_TRACE(arch.name);
    const ModelBundle bundle = testing::TinyCmuModel({.arch = arch.name, .channels = 8, .num_labels = 4});
    const auto model = StreamingModel::Create(bundle);
    if (arch.streams) {
      EXPECT_OK(model);
    } else {
      EXPECT_EQ(model.status().code(), absl::StatusCode::kInvalidArgument);
      EXPECT_NE(model.status().message().find(std::string("this model is ") + arch.name), std::string::npos)
          << model.status();
      EXPECT_NE(model.status().message().find("(dtfcn"), std::string::npos) << model.status();
    }
  }
}

}  // namespace
}  // namespace dtfcn

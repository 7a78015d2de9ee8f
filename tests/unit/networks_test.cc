#include "model/nets/networks.h"

#include <ATen/CPUGeneratorImpl.h>
#include <torch/torch.h>


#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"
#include "tests/unit/status_testing.h"

namespace dtfcn {
namespace {

v1::ArchitectureConfig Config(const std::string& name, int channels = 16) {
  v1::ArchitectureConfig c;
  c.set_name(name);
  c.set_num_joints(5);
  c.set_num_classes(4);
  c.set_channels(channels);
  if (name == "ed_tcn") c.set_kernel_width(5);
  return c;
}

std::unique_ptr<Network> Build(v1::ArchitectureConfig c) {
  EXPECT_OK(CompleteArchitecture(&c));
  auto net = CreateNetwork(c);
  EXPECT_OK(net);
  (*net)->module()->eval();
  return *std::move(net);
}

TEST(ArchitectureTest, DtfcnReceptiveFieldIsWToTheFifth) {
  for (int w = 2; w <= 5; ++w) {
    v1::ArchitectureConfig c = Config("dtfcn");
    c.set_kernel_width(w);
    ASSERT_OK(CompleteArchitecture(&c));
    EXPECT_EQ(c.receptive_field_frames(), static_cast<int64_t>(std::pow(w, 5))) << "w=" << w;
    EXPECT_EQ(c.num_layers(), 4);
  }
  v1::ArchitectureConfig c = Config("dtfcn", 128);
  c.set_num_joints(31);
  c.set_num_classes(10);
  ASSERT_OK(CompleteArchitecture(&c));
  EXPECT_EQ(c.receptive_field_frames(), 243);
  EXPECT_EQ(c.lookahead_frames(), 121);
  // (3*31*3 + 1) * 128 + 4 * (128*128*3 + 128) + (128 + 1) * 10
  EXPECT_EQ(c.parameter_count(), 35840 + 197120 + 1290);
}

// A spec over the budget is refused by its count alone: ed_tcn at 1024
// channels and width 101 has ~0.6 G parameters, which are never allocated.
TEST(ArchitectureTest, ParameterBudgetRefusesByCountWithoutBuilding) {
  v1::ArchitectureConfig c = Config("ed_tcn", 1024);
  c.set_kernel_width(101);
  c.set_num_joints(31);
  ASSERT_OK(CompleteArchitecture(&c));
  EXPECT_GT(c.parameter_count(), 500'000'000);
  const absl::Status s = CheckParameterBudget(c, 20'000'000, "--max_model_parameters");
  EXPECT_EQ(s.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(s.message().find("--max_model_parameters"), std::string::npos) << s;
  EXPECT_NE(s.message().find("MiB"), std::string::npos) << s;
  EXPECT_OK(CheckParameterBudget(c, 0, "--max_model_parameters"));  // 0: no limit
  v1::ArchitectureConfig small = Config("dtfcn");
  ASSERT_OK(CompleteArchitecture(&small));
  EXPECT_OK(CheckParameterBudget(small, small.parameter_count(), "--max_model_parameters"));
  EXPECT_FALSE(CheckParameterBudget(small, small.parameter_count() - 1, "--max_model_parameters").ok());
}

// A stacked LSTM's between-layer dropout draws from the thread's generator
// (ScopedDropoutGenerator), never from LibTorch's global one: two training
// forwards under equal generators agree, and the global generator does not move.
TEST(ArchitectureTest, LstmDropoutDrawsFromTheThreadsGenerator) {
  v1::ArchitectureConfig c = Config("lstm", 8);
  c.set_num_layers(3);
  c.set_dropout(0.5);
  auto net = Build(c);
  net->module()->train();
  const torch::Tensor x = torch::rand({2, 3, 5, 20});
  auto forward_with = [&](uint64_t seed) {
    at::Generator g = at::make_generator<at::CPUGeneratorImpl>(seed);
    const ScopedDropoutGenerator use(&g);
    return net->Forward(x, torch::Tensor()).detach();
  };
  torch::manual_seed(77);
  const torch::Tensor a = forward_with(9);
  const torch::Tensor global_after = torch::rand({4});
  torch::manual_seed(77);
  const torch::Tensor b = forward_with(9);
  EXPECT_TRUE(torch::equal(torch::rand({4}), global_after)) << "the global generator moved";
  EXPECT_TRUE(torch::equal(a, b));
  EXPECT_FALSE(torch::equal(a, forward_with(10))) << "dropout between layers must depend on the generator";
}

TEST(ArchitectureTest, RefusesBadConfigs) {
  v1::ArchitectureConfig c = Config("dtfcn");
  c.set_kernel_width(7);
  EXPECT_EQ(CompleteArchitecture(&c).code(), absl::StatusCode::kInvalidArgument);
  v1::ArchitectureConfig u = Config("transformer");
  auto s = CompleteArchitecture(&u);
  EXPECT_NE(s.message().find("unknown architecture 'transformer'"), std::string::npos) << s;
  v1::ArchitectureConfig k = Config("dtfcn");
  k.set_num_classes(1);
  EXPECT_FALSE(CompleteArchitecture(&k).ok());
}

class AllArchitecturesTest : public ::testing::TestWithParam<std::string> {};

TEST_P(AllArchitecturesTest, ShapesAndPaddingInvariance) {
  torch::manual_seed(3);
  auto net = Build(Config(GetParam()));
  torch::NoGradGuard no_grad;
  const int64_t t_long = 50, t_short = 37;
  torch::Tensor a = torch::rand({1, 3, 5, t_long});
  torch::Tensor b = torch::rand({1, 3, 5, t_short});
  torch::Tensor alone = net->Forward(b, torch::Tensor());
  ASSERT_EQ(alone.sizes(), (std::vector<int64_t>{1, 4, t_short}));
  // The short sequence padded into a batch with the long one.
  torch::Tensor x = torch::zeros({2, 3, 5, t_long});
  x[0].copy_(a[0]);
  x[1].narrow(2, 0, t_short).copy_(b[0]);
  torch::Tensor mask = torch::zeros({2, 1, t_long});
  mask[0].fill_(1);
  mask[1].narrow(1, 0, t_short).fill_(1);
  torch::Tensor batched = net->Forward(x, mask);
  ASSERT_EQ(batched.sizes(), (std::vector<int64_t>{2, 4, t_long}));
  EXPECT_TRUE(torch::allclose(batched[1].narrow(1, 0, t_short), alone[0], 1e-4, 1e-5));
  EXPECT_TRUE(torch::allclose(batched[0], net->Forward(a, torch::Tensor())[0], 1e-4, 1e-5));
}

// The count CompleteArchitecture reports without building equals the built
// network's, for every architecture, over widths, depths and directions.
TEST_P(AllArchitecturesTest, ParameterCountIsTheBuiltNetworks) {
  for (const int channels : {3, 16, 33}) {
    for (const int layers : {1, 2, 3}) {
      for (const bool bidirectional : {false, true}) {
        v1::ArchitectureConfig c = Config(GetParam(), channels);
        c.set_num_layers(GetParam() == "tdnn" ? 0 : layers);
        c.set_bidirectional(bidirectional && GetParam() == "lstm");
        c.set_num_joints(7);
        ASSERT_OK(CompleteArchitecture(&c));
        auto net = CreateNetwork(c);
        ASSERT_OK(net);
        EXPECT_EQ(c.parameter_count(), CountParameters(**net)) << c.ShortDebugString();
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Nets, AllArchitecturesTest, ::testing::ValuesIn(ArchitectureNames()),
                         [](const auto& info) { return info.param; });

// Output frame `probe` depends on input frames probe - before ..
// probe + lookahead and on no others (before = receptive field - 1 - lookahead;
// the past edge is probed where it lies inside the take).
void ExpectContextIsExact(v1::ArchitectureConfig c) {
  ASSERT_OK(CompleteArchitecture(&c));
  torch::manual_seed(5);
  auto net = Build(c);
  torch::NoGradGuard no_grad;
  const int64_t t = 100, probe = 40, look = c.lookahead_frames();
  const int64_t before = c.receptive_field_frames() - 1 - look;
  const torch::Tensor x = torch::rand({1, 3, 5, t});
  const torch::Tensor base = net->Forward(x, torch::Tensor()).narrow(2, probe, 1);
  // Whether output `probe` stays the same when input frames [first, first + count) change.
  auto unchanged_by = [&](int64_t first, int64_t count) {
    torch::Tensor y = x.clone();
    y.narrow(3, first, count).add_(5.0);
    return torch::allclose(net->Forward(y, torch::Tensor()).narrow(2, probe, 1), base, 1e-5, 1e-6);
  };
  const std::string what = absl::StrCat(c.name(), " with lookahead ", look, ", receptive field ", c.receptive_field_frames());
  EXPECT_TRUE(unchanged_by(probe + look + 1, t - probe - look - 1)) << what << ": frames past the lookahead must not matter";
  EXPECT_FALSE(unchanged_by(probe + look, 1)) << what << ": frame t + lookahead must matter";
  if (before <= probe) {
    if (before < probe) {
      EXPECT_TRUE(unchanged_by(0, probe - before)) << what << ": frames before the field must not matter";
    }
    EXPECT_FALSE(unchanged_by(probe - before, 1)) << what << ": frame t - before must matter";
  }
}

TEST(ArchitectureTest, LookaheadIsExact) {
  for (const std::string name : {"dtfcn", "dtfcn_causal", "wavenet", "tdnn"}) {
    v1::ArchitectureConfig c = Config(name);
    if (name.starts_with("dtfcn")) c.set_kernel_width(2);  // receptive field 32, small enough to probe
    ExpectContextIsExact(c);
  }
}

// A lookahead budget moves context from the future to the past: the
// receptive field stays w^5 and the lookahead is min(budget, the symmetric one).
TEST(ArchitectureTest, LookaheadBudgetIsExactForEveryBudget) {
  for (const int64_t budget : {0, 1, 3, 7, 15, 16, 40}) {
    v1::ArchitectureConfig c = Config("dtfcn");
    c.set_kernel_width(2);
    c.set_max_lookahead_frames(budget);
    ASSERT_OK(CompleteArchitecture(&c));
    EXPECT_EQ(c.lookahead_frames(), std::min<int64_t>(budget, 16)) << budget;
    EXPECT_EQ(c.receptive_field_frames(), 32) << budget;
    ExpectContextIsExact(c);
  }
  v1::ArchitectureConfig reference = Config("dtfcn", 128), budgeted = reference;
  budgeted.set_max_lookahead_frames(30);
  ASSERT_OK(CompleteArchitecture(&reference));
  ASSERT_OK(CompleteArchitecture(&budgeted));
  EXPECT_EQ(budgeted.lookahead_frames(), 30);
  EXPECT_EQ(budgeted.receptive_field_frames(), 243);
  EXPECT_EQ(budgeted.parameter_count(), reference.parameter_count()) << "the budget moves padding, not weights";
  // A budget of zero is the causal DTFCN.
  v1::ArchitectureConfig zero = Config("dtfcn"), causal = Config("dtfcn_causal");
  zero.set_max_lookahead_frames(0);
  ASSERT_OK(CompleteArchitecture(&zero));
  ASSERT_OK(CompleteArchitecture(&causal));
  EXPECT_EQ(zero.lookahead_frames(), 0);
  EXPECT_EQ(zero.receptive_field_frames(), causal.receptive_field_frames());
}

TEST(ArchitectureTest, LookaheadBudgetIsCheckedAndConverted) {
  v1::ArchitectureConfig negative = Config("dtfcn");
  negative.set_max_lookahead_frames(-1);
  EXPECT_NE(CompleteArchitecture(&negative).message().find("max_lookahead_frames must be >= 0"), std::string::npos);
  // An architecture of fixed lookahead takes a budget it keeps within, and refuses a smaller one.
  v1::ArchitectureConfig tdnn = Config("tdnn");
  tdnn.set_max_lookahead_frames(11);
  EXPECT_OK(CompleteArchitecture(&tdnn));
  tdnn.set_max_lookahead_frames(5);
  const absl::Status fixed = CompleteArchitecture(&tdnn);
  EXPECT_EQ(fixed.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(fixed.message().find("'tdnn' cannot keep within a lookahead of 5 frames: its lookahead is fixed at 11"),
            std::string::npos)
      << fixed;
  // Seconds become frames at the model's rate, rounded down.
  v1::ArchitectureConfig s = Config("dtfcn");
  s.set_max_lookahead_seconds(0.5);
  EXPECT_NE(CompleteArchitecture(&s).message().find("max_lookahead_seconds is turned into"), std::string::npos);
  ASSERT_OK(ResolveLookaheadBudget(&s, 60));
  EXPECT_EQ(s.max_lookahead_frames(), 30);
  v1::ArchitectureConfig eighth = Config("dtfcn");
  eighth.set_max_lookahead_seconds(0.125);
  ASSERT_OK(ResolveLookaheadBudget(&eighth, 60));
  EXPECT_EQ(eighth.max_lookahead_frames(), 7);
  v1::ArchitectureConfig both = Config("dtfcn");
  both.set_max_lookahead_seconds(1);
  both.set_max_lookahead_frames(20);
  EXPECT_NE(ResolveLookaheadBudget(&both, 60).message().find("not both: 1 s is 60 frames at 60 Hz, not 20"),
            std::string::npos);
  v1::ArchitectureConfig bad = Config("dtfcn");
  bad.set_max_lookahead_seconds(-0.5);
  EXPECT_EQ(ResolveLookaheadBudget(&bad, 60).code(), absl::StatusCode::kInvalidArgument);
  v1::ArchitectureConfig unset = Config("dtfcn");
  ASSERT_OK(ResolveLookaheadBudget(&unset, 60));
  EXPECT_FALSE(unset.has_max_lookahead_frames());
}

// Completing a config counts its parameters without building the network,
// so it draws nothing: a seeded draw is the same with or without it.
TEST(ArchitectureTest, CompletingAConfigLeavesTheGlobalGeneratorAlone) {
  torch::manual_seed(77);
  const torch::Tensor expected = torch::rand({8});
  torch::manual_seed(77);
  for (const std::string& name : ArchitectureNames()) {
    v1::ArchitectureConfig c = Config(name);
    ASSERT_OK(CompleteArchitecture(&c));
  }
  EXPECT_TRUE(torch::equal(torch::rand({8}), expected));
}

// Training initialises each fold's weights from a generator of its own:
// exactly the values LibTorch's constructors draw from its global generator
// under the same seed, for every architecture (so results are unchanged).
TEST_P(AllArchitecturesTest, InitializeWeightsDrawsWhatLibTorchsSeededConstructorsDraw) {
  v1::ArchitectureConfig c = Config(GetParam());
  if (GetParam() == "lstm") {
    c.set_num_layers(2);
    c.set_bidirectional(true);
  }
  ASSERT_OK(CompleteArchitecture(&c));
  torch::manual_seed(123);
  auto seeded = CreateNetwork(c);
  auto drawn = CreateNetwork(c);  // the global generator has moved on: other values
  ASSERT_OK(seeded);
  ASSERT_OK(drawn);
  at::Generator own = at::make_generator<at::CPUGeneratorImpl>(123);
  InitializeWeights(**drawn, own);
  const auto expected = (*seeded)->module()->named_parameters();
  const auto got = (*drawn)->module()->named_parameters();
  ASSERT_EQ(expected.size(), got.size());
  for (const auto& p : expected) {
    EXPECT_TRUE(torch::equal(p.value(), got[p.key()])) << GetParam() << " " << p.key();
  }
}

TEST(ArchitectureTest, FlopsOfTheReferenceDtfcn) {
  v1::ArchitectureConfig c = Config("dtfcn", 128);
  c.set_num_joints(31);
  c.set_num_classes(10);
  ASSERT_OK(CompleteArchitecture(&c));
  // ~0.70 GFLOP for 1500 frames (architecture guide).
  EXPECT_NEAR(ForwardFlops(c, 1500) / 1e9, 0.70, 0.03);
}

}  // namespace
}  // namespace dtfcn

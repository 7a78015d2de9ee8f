#include "model/nets/networks.h"

#include <torch/torch.h>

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

INSTANTIATE_TEST_SUITE_P(Nets, AllArchitecturesTest, ::testing::ValuesIn(ArchitectureNames()),
                         [](const auto& info) { return info.param; });

// Output frame t may depend on input frames up to t + lookahead and no further.
TEST(ArchitectureTest, LookaheadIsExact) {
  for (const std::string name : {"dtfcn", "dtfcn_causal", "wavenet", "tdnn"}) {
    v1::ArchitectureConfig c = Config(name);
    if (name.starts_with("dtfcn")) c.set_kernel_width(2);  // receptive field 32, small enough to probe
    ASSERT_OK(CompleteArchitecture(&c));
    torch::manual_seed(5);
    auto net = Build(c);
    torch::NoGradGuard no_grad;
    const int64_t t = 80, probe = 20, look = c.lookahead_frames();
    torch::Tensor x = torch::rand({1, 3, 5, t});
    torch::Tensor base = net->Forward(x, torch::Tensor());
    torch::Tensor beyond = x.clone();
    beyond.narrow(3, probe + look + 1, t - probe - look - 1).add_(5.0);
    EXPECT_TRUE(torch::allclose(net->Forward(beyond, torch::Tensor()).narrow(2, 0, probe + 1),
                                base.narrow(2, 0, probe + 1), 1e-5, 1e-6))
        << name << ": frames past the lookahead must not matter";
    torch::Tensor at_edge = x.clone();
    at_edge.narrow(3, probe + look, 1).add_(5.0);
    EXPECT_FALSE(torch::allclose(net->Forward(at_edge, torch::Tensor()).narrow(2, probe, 1),
                                 base.narrow(2, probe, 1), 1e-5, 1e-6))
        << name << ": frame t + lookahead must matter";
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

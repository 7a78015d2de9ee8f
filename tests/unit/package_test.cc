#include "model/package/package.h"

#include <torch/torch.h>

#include <cmath>
#include <filesystem>
#include <thread>

#include "gtest/gtest.h"
#include "model/io/kinematics.h"
#include "model/package/servable.h"
#include "model/util/file_util.h"
#include "tests/unit/status_testing.h"
#include "tests/unit/test_models.h"

namespace dtfcn {
namespace {

namespace fs = std::filesystem;

fs::path Dir(const std::string& name) {
  fs::path dir = fs::path(::testing::TempDir()) / ("package_test_" + name);
  fs::remove_all(dir);
  return dir;
}

ModelBundle RandomBundle(const std::string& arch = "dtfcn") {
  return testing::TinyCmuModel({.arch = arch});
}

TEST(PackageTest, SaveLoadRoundTripGivesTheSameOutputs) {
  const fs::path dir = Dir("roundtrip");
  ModelBundle bundle = RandomBundle();
  ASSERT_OK(SavePackage(dir.string(), bundle));
  auto loaded = LoadPackage(dir.string());
  ASSERT_OK(loaded);
  EXPECT_EQ(loaded->card.SerializeAsString(), bundle.card.SerializeAsString());
  torch::NoGradGuard no_grad;
  bundle.network->module()->eval();
  torch::Tensor x = torch::rand({1, 3, 31, 300});
  EXPECT_TRUE(torch::allclose(bundle.network->Forward(x, {}), loaded->network->Forward(x, {}), 1e-6, 1e-7));
}

TEST(PackageTest, WeightsOfAnotherArchitectureAreRefused) {
  const fs::path dir = Dir("mismatch");
  ModelBundle bundle = RandomBundle();
  ASSERT_OK(SavePackage(dir.string(), bundle));
  // Same architecture name, other width: the card no longer matches the weights.
  v1::ModelCard card = bundle.card;
  card.mutable_architecture()->set_channels(12);
  ASSERT_OK(CompleteArchitecture(card.mutable_architecture()));
  ASSERT_OK(WriteFileAtomically((dir / kModelCardFile).string(), CardToJson(card)));
  auto loaded = LoadPackage(dir.string());
  EXPECT_EQ(loaded.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(loaded.status().message().find("weights.pt"), std::string::npos) << loaded.status();
  // Another architecture altogether.
  card = bundle.card;
  card.mutable_architecture()->set_name("tdnn");
  card.mutable_architecture()->set_kernel_width(0);
  ASSERT_OK(CompleteArchitecture(card.mutable_architecture()));
  ASSERT_OK(WriteFileAtomically((dir / kModelCardFile).string(), CardToJson(card)));
  EXPECT_FALSE(LoadPackage(dir.string()).ok());
}

TEST(PackageTest, CorruptFilesAreRefusedWithTheirNames) {
  const fs::path dir = Dir("corrupt");
  ModelBundle bundle = RandomBundle();
  ASSERT_OK(SavePackage(dir.string(), bundle));
  ASSERT_OK(WriteFileAtomically((dir / kWeightsFile).string(), "not a torch archive"));
  auto bad_weights = LoadPackage(dir.string());
  EXPECT_EQ(bad_weights.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(bad_weights.status().message().find("weights.pt"), std::string::npos);
  ASSERT_OK(WriteFileAtomically((dir / kModelCardFile).string(), "{\"label_names\": 3}"));
  auto bad_card = LoadPackage(dir.string());
  EXPECT_NE(bad_card.status().message().find("model_card.json"), std::string::npos) << bad_card.status();
  v1::ModelCard card = bundle.card;
  card.add_label_names("d");  // 4 labels, 3 classes
  ASSERT_OK(WriteFileAtomically((dir / kModelCardFile).string(), CardToJson(card)));
  EXPECT_NE(LoadPackage(dir.string()).status().message().find("num_classes 3 but 4 label_names"), std::string::npos);
  EXPECT_EQ(LoadPackage(Dir("absent").string()).status().code(), absl::StatusCode::kNotFound);
}

TEST(PackageTest, PublishNumbersVersionsAndHidesPartialOnes) {
  const fs::path dir = Dir("publish");
  ModelBundle bundle = RandomBundle();
  auto v1 = PublishPackage(dir.string(), bundle);
  ASSERT_OK(v1);
  EXPECT_EQ(*v1, 1);
  auto v2 = PublishPackage(dir.string(), bundle);
  ASSERT_OK(v2);
  EXPECT_EQ(*v2, 2);
  EXPECT_EQ(bundle.card.parent_version(), 1);
  auto loaded = LoadPackage((dir / "2").string());
  ASSERT_OK(loaded);
  EXPECT_EQ(loaded->card.version(), 2);
  EXPECT_EQ(loaded->card.model_name(), dir.filename().string()) << "a card without a name takes its folder's";
  // A half-written package under a non-numeric name is not a version.
  fs::create_directories(dir / ".publish-123-0");
  fs::create_directories(dir / "tmp");
  EXPECT_EQ(ListVersions(dir.string()), (std::vector<int64_t>{1, 2}));
  // Nothing temporary is left behind by a publish.
  int hidden = 0;
  for (const auto& e : fs::directory_iterator(dir)) hidden += e.path().filename().string().starts_with(".publish-");
  EXPECT_EQ(hidden, 1);  // only the one made by hand
}

TEST(PackageTest, ConcurrentPublishersGetDistinctVersions) {
  const fs::path dir = Dir("concurrent");
  std::vector<int64_t> got(4);
  std::vector<std::thread> threads;
  for (int i = 0; i < 4; ++i) {
    threads.emplace_back([&, i] {
      ModelBundle bundle = RandomBundle();
      auto v = PublishPackage(dir.string(), bundle);
      got[i] = v.ok() ? *v : -1;
    });
  }
  for (auto& t : threads) t.join();
  std::sort(got.begin(), got.end());
  EXPECT_EQ(got, (std::vector<int64_t>{1, 2, 3, 4}));
}

TEST(ServableTest, SegmentsARealRecordingAtItsOwnRate) {
  auto servable = Servable::Create(RandomBundle());
  ASSERT_OK(servable);
  auto motion = ReadMotionFromBvhFile(DTFCN_CMU_BVH("01_01.bvh"));
  ASSERT_OK(motion);
  auto out = (*servable)->Segment(*motion, true);
  ASSERT_OK(out);
  EXPECT_EQ(static_cast<int64_t>(out->labels.size()), motion->num_frames);  // 120 Hz in, 120 Hz out
  EXPECT_EQ(out->model_frames, 1376);                                        // 2752 frames at 60 Hz
  ASSERT_EQ(out->probabilities.size(), out->labels.size() * 3);
  for (size_t t = 0; t < out->labels.size(); t += 101) {
    const float* p = &out->probabilities[t * 3];
    EXPECT_NEAR(p[0] + p[1] + p[2], 1.0f, 1e-5);
    EXPECT_FLOAT_EQ(out->confidence[t], p[out->labels[t]]);
  }
}

TEST(ServableTest, TheCardsTemperatureDividesTheLogits) {
  ModelBundle hot = RandomBundle();  // the same weights (seeded) with a fitted temperature of 2
  hot.card.mutable_cross_validation()->mutable_calibration()->set_temperature(2);
  auto plain = Servable::Create(RandomBundle());
  auto calibrated = Servable::Create(std::move(hot));
  ASSERT_OK(plain);
  ASSERT_OK(calibrated);
  auto motion = ReadMotionFromBvhFile(DTFCN_CMU_BVH("01_01.bvh"));
  ASSERT_OK(motion);
  auto a = (*plain)->Segment(*motion, true), b = (*calibrated)->Segment(*motion, true);
  ASSERT_OK(a);
  ASSERT_OK(b);
  EXPECT_EQ(a->labels, b->labels) << "a temperature never changes the most likely label";
  bool differs = false;
  for (size_t t = 0; t < a->labels.size(); t += 37) {
    const float* p = &a->probabilities[t * 3];
    const float* q = &b->probabilities[t * 3];
    // softmax(z / 2): log-probability differences halve.
    EXPECT_NEAR(std::log(q[0] / q[1]), std::log(p[0] / p[1]) / 2, 1e-4) << "frame " << t;
    EXPECT_NEAR(std::log(q[2] / q[1]), std::log(p[2] / p[1]) / 2, 1e-4) << "frame " << t;
    differs = differs || std::abs(p[0] - q[0]) > 1e-3;
  }
  EXPECT_TRUE(differs);
}

TEST(ServableTest, MissingJointsAndBadValuesAreInvalidArgument) {
  auto servable = Servable::Create(RandomBundle());
  ASSERT_OK(servable);
  auto motion = ReadMotionFromBvhFile(DTFCN_CMU_BVH("01_01.bvh"));
  ASSERT_OK(motion);
  Motion renamed = *motion;
  renamed.joint_names[5] = "Toe";
  auto missing = (*servable)->Segment(renamed, false);
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(missing.status().message().find("LeftToeBase"), std::string::npos) << missing.status();
  Motion nan = *motion;
  nan.positions[100] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ((*servable)->Segment(nan, false).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace dtfcn

#include "model/repository/repository.h"

#include <torch/torch.h>

#include <atomic>
#include <filesystem>
#include <thread>

#include "gtest/gtest.h"
#include "model/io/kinematics.h"
#include "model/util/file_util.h"
#include "tests/unit/status_testing.h"
#include "tests/unit/test_dir.h"
#include "tests/unit/test_models.h"

namespace dtfcn {
namespace {

namespace fs = std::filesystem;

ModelBundle TinyBundle(uint64_t seed) { return testing::TinyCmuModel({.seed = seed}); }

class RepositoryTest : public ::testing::Test {
 protected:
  void SetUp() override {
    base_ = testing::FreshTestDir("repository_test");
  }
  int64_t Publish(const std::string& name, uint64_t seed = 1) {
    ModelBundle b = TinyBundle(seed);
    auto v = PublishPackage((base_ / name).string(), b);
    EXPECT_OK(v);
    return *v;
  }
  RepositoryOptions Options() {
    RepositoryOptions o;
    o.base_path = base_.string();
    o.poll_seconds = 0;
    o.on_load = [this](const std::string&, int64_t v, const absl::Status& s, double) {
      ++loads_;
      if (!s.ok()) ++failures_;
    };
    return o;
  }
  fs::path base_;
  std::atomic<int> loads_{0}, failures_{0};
};

TEST_F(RepositoryTest, MissingBasePathIsNotFound) {
  RepositoryOptions o = Options();
  o.base_path = (base_ / "nope").string();
  EXPECT_EQ(ModelRepository::Create(o).status().code(), absl::StatusCode::kNotFound);
}

TEST_F(RepositoryTest, LoadsSwapsAndUnloadsAfterTheLastHolder) {
  Publish("walker");
  auto repo = ModelRepository::Create(Options());
  ASSERT_OK(repo);
  auto v1 = (*repo)->Get("walker", 0);
  ASSERT_OK(v1);
  EXPECT_EQ((*v1)->version, 1);
  EXPECT_NE((*v1)->streaming, nullptr);
  EXPECT_TRUE((*repo)->AnyReady());
  std::weak_ptr<const ServedVersion> weak = *v1;

  Publish("walker", 2);
  ASSERT_OK((*repo)->PollOnce());
  auto latest = (*repo)->Get("walker", 0);
  ASSERT_OK(latest);
  EXPECT_EQ((*latest)->version, 2);
  // Version 1 left the repository but the request holding it can finish.
  EXPECT_EQ((*repo)->Get("walker", 1).status().code(), absl::StatusCode::kNotFound);
  auto motion = ReadMotionFromBvhFile(DTFCN_CMU_BVH("01_03.bvh"));
  EXPECT_OK((*v1)->servable->Segment(*motion, false));
  EXPECT_FALSE(weak.expired());
  v1 = absl::StatusOr<std::shared_ptr<const ServedVersion>>(absl::CancelledError("released"));
  EXPECT_TRUE(weak.expired()) << "freed once its last holder let go";
  const auto list = (*repo)->List();
  ASSERT_EQ(list.size(), 1u);
  ASSERT_EQ(list[0].versions.size(), 1u);
  EXPECT_EQ(list[0].versions[0].version, 2);
  EXPECT_EQ(list[0].versions[0].state, VersionState::kReady);
}

TEST_F(RepositoryTest, BrokenVersionNeverReplacesAWorkingOne) {
  Publish("walker");
  auto repo = ModelRepository::Create(Options());
  ASSERT_OK(repo);
  const int64_t broken = Publish("walker", 2);
  ASSERT_OK(WriteFileAtomically((base_ / "walker" / std::to_string(broken) / kWeightsFile).string(), "garbage"));
  ASSERT_OK((*repo)->PollOnce());
  EXPECT_EQ((*(*repo)->Get("walker", 0))->version, 1) << "the working version keeps serving";
  EXPECT_EQ(failures_, 1);
  const auto list = (*repo)->List();
  ASSERT_EQ(list[0].versions.size(), 2u);
  EXPECT_EQ(list[0].versions[1].state, VersionState::kError);
  EXPECT_NE(list[0].versions[1].reason.find("weights.pt"), std::string::npos) << list[0].versions[1].reason;
  EXPECT_EQ((*repo)->Get("walker", 2).status().code(), absl::StatusCode::kFailedPrecondition);
  // Not retried until the folder changes...
  const int loads = loads_;
  ASSERT_OK((*repo)->PollOnce());
  EXPECT_EQ(loads_, loads);
  // ...then retried, and it takes over.
  ModelBundle fixed = TinyBundle(3);
  fixed.card.set_version(broken);
  ASSERT_OK(SavePackage((base_ / "walker" / std::to_string(broken)).string(), fixed));
  ASSERT_OK((*repo)->PollOnce());
  EXPECT_EQ((*(*repo)->Get("walker", 0))->version, 2);
  EXPECT_EQ((*repo)->List()[0].versions.size(), 1u);
}

TEST_F(RepositoryTest, LookupErrors) {
  Publish("walker");
  fs::create_directories(base_ / "walker" / ".publish-99-0");  // half-written: ignored
  fs::create_directories(base_ / "walker" / "notes");
  auto repo = ModelRepository::Create(Options());
  ASSERT_OK(repo);
  EXPECT_OK((*repo)->Get("", 0)) << "the only model needs no name";
  EXPECT_EQ((*repo)->Get("runner", 0).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ((*repo)->Get("walker", 7).status().code(), absl::StatusCode::kNotFound);
  // A model whose only version is broken is known but not ready.
  const int64_t v = Publish("dancer");
  ASSERT_OK(WriteFileAtomically((base_ / "dancer" / std::to_string(v) / kModelCardFile).string(), "{}"));
  ASSERT_OK((*repo)->PollOnce());
  EXPECT_EQ((*repo)->Get("dancer", 0).status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ((*repo)->Get("", 0).status().code(), absl::StatusCode::kInvalidArgument) << "two models: name one";
}

TEST_F(RepositoryTest, VersionPolicies) {
  Publish("walker");
  Publish("walker", 2);
  Publish("walker", 3);
  RepositoryOptions all = Options();
  all.policy = *ParseVersionPolicy("all");
  auto repo_all = ModelRepository::Create(all);
  ASSERT_OK(repo_all);
  EXPECT_EQ((*repo_all)->List()[0].versions.size(), 3u);
  EXPECT_OK((*repo_all)->Get("walker", 1));
  RepositoryOptions two = Options();
  two.policy = *ParseVersionPolicy("latest:2");
  EXPECT_EQ((*ModelRepository::Create(two))->List()[0].versions.size(), 2u);
  RepositoryOptions pinned = Options();
  pinned.policy = *ParseVersionPolicy("specific:1,3");
  auto repo_pinned = ModelRepository::Create(pinned);
  EXPECT_EQ((*(*repo_pinned)->Get("walker", 0))->version, 3);
  EXPECT_EQ((*repo_pinned)->Get("walker", 2).status().code(), absl::StatusCode::kNotFound);
  EXPECT_FALSE(ParseVersionPolicy("newest").ok());
  EXPECT_FALSE(ParseVersionPolicy("latest:0").ok());
  EXPECT_FALSE(ParseVersionPolicy("specific:x").ok());
}

TEST_F(RepositoryTest, PollerPicksUpNewVersionsByItself) {
  Publish("walker");
  RepositoryOptions o = Options();
  o.poll_seconds = 0.1;
  auto repo = ModelRepository::Create(o);
  ASSERT_OK(repo);
  Publish("walker", 2);
  int64_t seen = 0;
  for (int i = 0; i < 200 && seen != 2; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    seen = (*(*repo)->Get("walker", 0))->version;
  }
  EXPECT_EQ(seen, 2);
}

}  // namespace
}  // namespace dtfcn

// Fine-tuning (model/train/fine_tune.h): a canonical-body model trained on
// synthetic takes learns from real gait trials of three labs at three frame
// rates, left out one at a time; the new model starts from the parent's
// weights, keeps its architecture, rate, normalisation and labels, and its
// card records the parent and both datasets. Each held-out trial is scored
// against its lab's foot events.
#include "model/train/fine_tune.h"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "gtest/gtest.h"
#include "model/encode/body.h"
#include "model/eval/cross_validation.h"
#include "model/eval/hybrid_strikes.h"
#include "model/eval/metrics.h"
#include "model/nets/networks.h"
#include "model/synth/synth.h"
#include "model/util/file_util.h"
#include "tests/unit/status_testing.h"

namespace dtfcn {
namespace {

namespace fs = std::filesystem;

TrainOptions Tiny(int epochs) {
  TrainOptions o;
  o.architecture.set_channels(16);
  o.training.set_epochs(epochs);
  o.training.set_folds(2);
  o.training.set_batch_size(2);
  o.training.set_learning_rate(3e-3f);
  o.training.set_threads(2);
  o.training.set_final_fit(true);
  return o;
}

// A canonical-body model of synthetic takes at 30 Hz, published as REPO/synth/1.
const std::string& ParentPackage() {
  static const std::string* package = [] {
    const fs::path root = fs::path(::testing::TempDir()) / "fine_tune_test";
    fs::remove_all(root);
    SynthOptions synth;
    synth.num_sequences = 4;
    synth.min_frames = 300;
    synth.max_frames = 400;
    synth.frame_rate = 30;
    if (!WriteSynthDataset((root / "synth").string(), synth, "fine_tune_test").ok()) std::abort();
    TrainOptions options = Tiny(1);
    options.body = kCanonicalBody;
    auto outcome = RunCrossValidation(*LoadDataset((root / "synth").string()), options, nullptr);
    if (!outcome.ok() || !outcome->final_model) std::abort();
    outcome->final_model->card.set_model_name("synth");
    if (!PublishPackage((root / "repo" / "synth").string(), *outcome->final_model).ok()) std::abort();
    return new std::string((root / "repo" / "synth" / "1").string());
  }();
  return *package;
}

// Three real trials at 60, 100 and 120 Hz, labelled from their heel strikes.
Dataset RealTrials() {
  const fs::path dir = fs::path(::testing::TempDir()) / "fine_tune_test" / "real";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string gait = std::string(DTFCN_TEST_GAIT_DIR) + "/";
  fs::create_symlink(gait + "btkdata/c3d.org__sample04__sub_labels.c3d", dir / "sample04.c3d");
  fs::create_symlink(gait + "kineticstoolkit/walk.c3d", dir / "walk.c3d");
  fs::create_symlink(gait + "btkdata/others__FunctionalWalk.c3d", dir / "functional.c3d");
  EXPECT_OK(WriteFileAtomically((dir / "manifest.json").string(), R"({"name": "real", "frame_rate": 100,
      "label_names": ["right_step", "left_step"],
      "sequences": [{"motion": "sample04.c3d", "labels_from_events": "gait_steps"},
                    {"motion": "walk.c3d", "labels_from_events": "gait_steps"},
                    {"motion": "functional.c3d", "labels_from_events": "gait_steps"}]})"));
  auto dataset = LoadDataset(dir.string());
  EXPECT_OK(dataset);
  return *std::move(dataset);
}

// The largest difference between two networks' parameters of the same name
// and shape (a model of other labels has another classifier).
double LargestWeightChange(Network& a, Network& b) {
  double largest = 0;
  const auto pa = a.module()->named_parameters(true);
  const auto pb = b.module()->named_parameters(true);
  for (const auto& item : pa) {
    const torch::Tensor* other = pb.find(item.key());
    if (other == nullptr || other->sizes() != item.value().sizes()) continue;
    largest = std::max(largest, (item.value() - *other).abs().max().item<double>());
  }
  return largest;
}

TEST(FineTuneTest, StartsFromTheParentKeepsItsInputsAndScoresEachHeldOutTrial) {
  auto parent = LoadPackage(ParentPackage());
  ASSERT_OK(parent);
  const Dataset real = RealTrials();
  TrainOptions options = Tiny(1);
  options.training.set_folds(3);  // one trial out at a time
  options.training.set_learning_rate(1e-7f);  // the weights barely move: they are the parent's
  options.init_from = ParentPackage();
  auto outcome = RunCrossValidation(real, options, nullptr);
  ASSERT_OK(outcome);
  const v1::ModelCard& card = outcome->final_model->card;
  EXPECT_LT(LargestWeightChange(*outcome->final_model->network, *parent->network), 1e-4);
  EXPECT_EQ(card.body(), kCanonicalBody);
  EXPECT_DOUBLE_EQ(card.frame_rate(), 30);
  EXPECT_EQ(card.architecture().channels(), 16);
  EXPECT_EQ(card.label_names_size(), parent->card.label_names_size());  // the parent's labels, in its order
  EXPECT_EQ(card.label_names(1), "left_step");
  EXPECT_EQ(card.normalization().SerializeAsString(), parent->card.normalization().SerializeAsString());
  EXPECT_EQ(card.dataset_name(), "real");
  EXPECT_EQ(card.dataset_fingerprint(), real.fingerprint);
  EXPECT_EQ(card.fine_tuned_from().package(), ParentPackage());
  EXPECT_EQ(card.fine_tuned_from().model_name(), "synth");
  EXPECT_EQ(card.fine_tuned_from().version(), 1);
  EXPECT_EQ(card.fine_tuned_from().dataset_name(), parent->card.dataset_name());
  EXPECT_EQ(card.fine_tuned_from().dataset_fingerprint(), parent->card.dataset_fingerprint());

  // Each fold scored its held-out trial against the lab's events, the Zeni rule beside it.
  const v1::CrossValidation& cv = outcome->cross_validation;
  int64_t strikes = 0;
  for (int f = 0; f < 3; ++f) {
    ASSERT_EQ(cv.folds(f).gait_trials_size(), 1) << "fold " << f;
    const v1::GaitTrialMetrics& t = cv.folds(f).gait_trials(0);
    EXPECT_EQ(t.trial(), real.sequences[f].name + ".c3d");
    EXPECT_GT(t.model_strikes().truth(), 0);
    EXPECT_EQ(t.zeni_strikes().truth(), t.model_strikes().truth());
    EXPECT_EQ(t.hybrid_strikes().truth(), t.model_strikes().truth());
    // The hybrid keeps the model's strikes away from the take's ends.
    for (int foot = 0; foot < 2; ++foot) {
      const auto& model = foot == 0 ? t.model_strike_times().left_s() : t.model_strike_times().right_s();
      const auto& hybrid = foot == 0 ? t.hybrid_strike_times().left_s() : t.hybrid_strike_times().right_s();
      for (double m : model) {
        const bool kept = std::find(hybrid.begin(), hybrid.end(), m) != hybrid.end();
        const bool near_rule_end_strike = std::any_of(hybrid.begin(), hybrid.end(), [&](double h) {
          return std::find(model.begin(), model.end(), h) == model.end() && std::abs(h - m) <= kSameStepSeconds;
        });
        EXPECT_TRUE(kept || near_rule_end_strike) << "fold " << f << " foot " << foot << " strike " << m;
      }
    }
    strikes += t.model_strikes().truth();
  }
  EXPECT_EQ(cv.gait().trial(), "pooled (3 trials)");
  EXPECT_EQ(cv.gait().model_strikes().truth(), strikes);
  EXPECT_GT(cv.gait().zeni_strikes().matched_50ms(), 0);
  EXPECT_EQ(cv.gait().hybrid_strikes().truth(), strikes);
  EXPECT_NE(FormatCrossValidation(cv).find("walk.c3d"), std::string::npos);

  // Without the parent, training starts from fresh weights (of another seed:
  // the parent's final fit drew its own from seed 1 and barely moved them).
  TrainOptions fresh = options;
  fresh.init_from.clear();
  fresh.body = kCanonicalBody;
  fresh.training.set_seed(2);
  fresh.training.set_folds(2);
  auto scratch = RunCrossValidation(real, fresh, nullptr);
  ASSERT_OK(scratch);
  EXPECT_GT(LargestWeightChange(*scratch->final_model->network, *parent->network), 1e-2);
  EXPECT_FALSE(scratch->final_model->card.has_fine_tuned_from());
}

TEST(FineTuneTest, WhatDisagreesWithTheParentIsRefusedByName) {
  const Dataset real = RealTrials();
  auto refused = [&](TrainOptions options) {
    options.init_from = options.init_from.empty() ? ParentPackage() : options.init_from;
    Dataset copy = real;
    return AdoptParent(&options, &copy);
  };
  TrainOptions wider = Tiny(1);
  wider.architecture.set_channels(32);
  EXPECT_NE(refused(wider).message().find("architecture.channels is 32 but the parent"), std::string::npos)
      << refused(wider);
  TrainOptions other = Tiny(1);
  other.architecture.set_name("ed_tcn");
  EXPECT_NE(refused(other).message().find("architecture.name is ed_tcn"), std::string::npos);
  TrainOptions own_body = Tiny(1);
  own_body.body = "cmu";
  EXPECT_NE(refused(own_body).message().find("fine-tuning keeps the parent's body"), std::string::npos);
  TrainOptions rate = Tiny(1);
  rate.frame_rate = 60;
  EXPECT_NE(refused(rate).message().find("fine-tuning keeps the parent's rate"), std::string::npos);
  TrainOptions missing = Tiny(1);
  missing.init_from = ParentPackage() + "0";
  const absl::Status gone = refused(missing);
  EXPECT_EQ(gone.code(), absl::StatusCode::kNotFound) << gone;
  EXPECT_NE(gone.message().find("init_from " + ParentPackage() + "0"), std::string::npos) << gone;
  Dataset jogging = real;
  auto jog = LabelSet::Create({"jog", "left_step"});
  ASSERT_OK(jog);
  jogging.labels = *jog;
  TrainOptions options = Tiny(1);
  options.init_from = ParentPackage();
  const absl::Status label = AdoptParent(&options, &jogging);
  EXPECT_EQ(label.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(label.message().find("the dataset's label 'jog' is not one of the parent"), std::string::npos) << label;
}

// A replay dataset (some of the parent's own takes) joins every fold's
// training set and never its test set; its labels are renumbered like the
// data's; without a parent it is refused.
TEST(FineTuneTest, ReplayedTakesTrainInEveryFoldAndAreNeverTested) {
  ParentPackage();  // writes the synthetic takes it learnt from
  const Dataset real = RealTrials();
  const fs::path synth = fs::path(::testing::TempDir()) / "fine_tune_test" / "synth";
  auto replay = LoadDataset(synth.string());
  ASSERT_OK(replay);
  TrainOptions options = Tiny(1);
  options.training.set_folds(3);
  options.init_from = ParentPackage();
  options.replay = std::make_shared<const Dataset>(*replay);
  Dataset adopted = real;
  ASSERT_OK(AdoptParent(&options, &adopted));
  ASSERT_OK(CompleteTrainOptions(&options));
  auto canonical = OnCanonicalBody(adopted, true);
  ASSERT_OK(canonical);
  auto replay_canonical = OnCanonicalBody(*options.replay, true);
  ASSERT_OK(replay_canonical);
  options.replay = std::make_shared<const Dataset>(*replay_canonical);
  auto fold = PrepareFold(*canonical, options, 0);
  ASSERT_OK(fold);
  EXPECT_EQ(fold->test.size(), 1u);
  EXPECT_EQ(fold->test_set.size(), 1u);
  EXPECT_EQ(fold->train_set.size(), 2 + replay->sequences.size());
  EXPECT_EQ(fold->train_labels.size(), fold->train_set.size());

  TrainOptions alone = Tiny(1);
  alone.replay = std::make_shared<const Dataset>(*replay);
  Dataset copy = real;
  EXPECT_NE(AdoptParent(&alone, &copy).message().find("a replay dataset is for fine-tuning"), std::string::npos);
  Dataset other = *replay;
  auto jog = LabelSet::Create({"jog"});
  ASSERT_OK(jog);
  other.labels = *jog;
  TrainOptions foreign = Tiny(1);
  foreign.init_from = ParentPackage();
  foreign.replay = std::make_shared<const Dataset>(other);
  copy = real;
  const absl::Status refused = AdoptParent(&foreign, &copy);
  EXPECT_NE(refused.message().find("replay dataset " + other.name + ": the dataset's label 'jog'"), std::string::npos)
      << refused;
}

}  // namespace
}  // namespace dtfcn

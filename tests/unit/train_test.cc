// End-to-end training on a tiny synthetic dataset (a few sequences, a few
// epochs): the loss goes down, the model beats the majority class, a
// resumed run equals an uninterrupted one, noise never touches test labels.
#include "model/eval/cross_validation.h"
#include "model/eval/evaluate.h"
#include "model/train/train.h"

#include <filesystem>
#include <map>
#include <thread>

#include "gtest/gtest.h"
#include "model/encode/body.h"
#include "model/eval/calibration.h"
#include "model/eval/metrics.h"
#include "model/io/motion_file.h"
#include "model/package/servable.h"
#include "model/synth/synth.h"
#include "model/util/file_util.h"
#include "tests/unit/status_testing.h"

namespace dtfcn {
namespace {

namespace fs = std::filesystem;

const Dataset& TinyDataset() {
  static const Dataset* dataset = [] {
    const fs::path dir = fs::path(::testing::TempDir()) / "train_test_data";
    fs::remove_all(dir);
    SynthOptions options;
    options.num_sequences = 6;
    options.min_frames = 400;
    options.max_frames = 500;
    options.frame_rate = 30;
    auto s = WriteSynthDataset(dir.string(), options, "train_test");
    if (!s.ok()) std::abort();
    return new Dataset(*LoadDataset(dir.string()));
  }();
  return *dataset;
}

TrainOptions Tiny(int epochs) {
  TrainOptions o;
  o.architecture.set_name("dtfcn");
  o.architecture.set_channels(24);
  o.training.set_epochs(epochs);
  o.training.set_folds(3);
  o.training.set_batch_size(2);
  o.training.set_learning_rate(3e-3f);
  o.training.set_threads(2);
  return o;
}

double MajorityBaseline(const Dataset& d, const std::vector<int>& test) {
  std::map<int, int64_t> counts;
  int64_t total = 0;
  for (int i : test) {
    for (int l : d.sequences[i].labels) ++counts[l], ++total;
  }
  int64_t best = 0;
  for (auto& [label, n] : counts) best = std::max(best, n);
  return 100.0 * static_cast<double>(best) / static_cast<double>(total);
}

TEST(TrainTest, LossFallsAndModelBeatsTheMajorityClass) {
  std::vector<double> losses;
  TrainOptions options = Tiny(30);
  options.architecture.set_channels(32);
  options.training.set_batch_size(1);
  options.training.set_learning_rate(1e-2f);
  auto result = RunFold(TinyDataset(), options, 0, [&](const EpochReport& r) {
    losses.push_back(r.loss);
    return true;
  });
  ASSERT_OK(result);
  ASSERT_EQ(losses.size(), 30u);
  EXPECT_LT(losses.back(), 0.7 * losses.front());
  const double baseline = MajorityBaseline(TinyDataset(), FoldTestSequences(6, 3, 0));
  EXPECT_GT(result->test().frame_accuracy(), baseline + 3) << "majority baseline " << baseline;
  EXPECT_EQ(result->test_sequences_size(), 2);
}

// Training on random windows still learns, and is another run than
// training on whole takes (the windows reach the batches).
TEST(TrainTest, TrainingOnCroppedTakesLearnsToo) {
  auto run = [](float crop_share, std::vector<double>* losses) {
    TrainOptions options = Tiny(30);
    options.architecture.set_channels(32);
    options.training.set_batch_size(1);
    options.training.set_learning_rate(1e-2f);
    options.training.set_crop_share(crop_share);
    return RunFold(TinyDataset(), options, 0, [losses](const EpochReport& r) {
      losses->push_back(r.loss);
      return true;
    });
  };
  std::vector<double> whole, cropped;
  ASSERT_OK(run(0.0f, &whole));
  auto result = run(0.5f, &cropped);
  ASSERT_OK(result);
  EXPECT_NE(whole, cropped);
  EXPECT_LT(cropped.back(), 0.7 * cropped.front());
  const double baseline = MajorityBaseline(TinyDataset(), FoldTestSequences(6, 3, 0));
  EXPECT_GT(result->test().frame_accuracy(), baseline + 3) << "majority baseline " << baseline;
}

TEST(TrainTest, ResumedRunEqualsUninterruptedRun) {
  const fs::path ckpt = fs::path(::testing::TempDir()) / "train_test_ckpt";
  fs::remove_all(ckpt);
  TrainOptions options = Tiny(6);
  auto straight = RunFold(TinyDataset(), options, 1, nullptr);
  ASSERT_OK(straight);
  options.checkpoint_dir = ckpt.string();
  auto stopped = RunFold(TinyDataset(), options, 1, [](const EpochReport& r) { return r.epoch < 3; });
  EXPECT_EQ(stopped.status().code(), absl::StatusCode::kCancelled);
  bool saw_resume = false;
  auto resumed = RunFold(TinyDataset(), options, 1, [&](const EpochReport& r) {
    if (r.resumed) {
      saw_resume = true;
      EXPECT_EQ(r.epoch, 3);
    }
    return true;
  });
  ASSERT_OK(resumed);
  EXPECT_TRUE(saw_resume);
  EXPECT_DOUBLE_EQ(resumed->test().frame_accuracy(), straight->test().frame_accuracy());
  EXPECT_DOUBLE_EQ(resumed->test().loss(), straight->test().loss());
  EXPECT_DOUBLE_EQ(resumed->train().loss(), straight->train().loss());
  // A checkpoint made with other options is not silently reused.
  TrainOptions other = options;
  other.training.set_learning_rate(1e-4f);
  EXPECT_EQ(RunFold(TinyDataset(), other, 1, nullptr).status().code(), absl::StatusCode::kFailedPrecondition);
}

// Each fold draws its dropout masks from a generator of its own (saved in
// its checkpoints), so two folds training at once, one of them stopped and
// resumed, end exactly as each does alone: as two trainer jobs with
// --max_concurrent_jobs 2 must.
TEST(TrainTest, ConcurrentFoldsWithDropoutResumeToTheirSoloResults) {
  for (const char* arch : {"dtfcn", "lstm"}) {
    SCOPED_TRACE(arch);
    TrainOptions a = Tiny(3), b = Tiny(3);
    for (TrainOptions* o : {&a, &b}) {
      o->architecture.set_name(arch);
      o->architecture.set_dropout(0.3);
      o->architecture.set_channels(arch == std::string("lstm") ? 8 : 16);
      if (arch == std::string("lstm")) o->architecture.set_num_layers(2);  // LibTorch's own between-layer dropout
      o->training.set_threads(1);
    }
    b.training.set_seed(12);
    auto losses_of = [](std::vector<double>* losses) {
      return [losses](const EpochReport& r) {
        losses->push_back(r.loss);
        return true;
      };
    };
    std::vector<double> solo_a, solo_b;
    auto alone_a = RunFold(TinyDataset(), a, 0, losses_of(&solo_a));
    auto alone_b = RunFold(TinyDataset(), b, 1, losses_of(&solo_b));
    ASSERT_OK(alone_a);
    ASSERT_OK(alone_b);

    const fs::path ckpt = fs::path(::testing::TempDir()) / (std::string("train_test_concurrent_") + arch);
    fs::remove_all(ckpt);
    a.checkpoint_dir = ckpt.string();
    std::vector<double> together_a, together_b;
    absl::StatusOr<v1::FoldResult> result_a, result_b, stopped;
    std::thread first([&] {
      stopped = RunFold(TinyDataset(), a, 0, [&](const EpochReport& r) {
        together_a.push_back(r.loss);
        return r.epoch < 1;
      });
      result_a = RunFold(TinyDataset(), a, 0, [&](const EpochReport& r) {
        if (!r.resumed) together_a.push_back(r.loss);
        return true;
      });
    });
    std::thread second([&] { result_b = RunFold(TinyDataset(), b, 1, losses_of(&together_b)); });
    first.join();
    second.join();
    EXPECT_EQ(stopped.status().code(), absl::StatusCode::kCancelled);
    ASSERT_OK(result_a);
    ASSERT_OK(result_b);
    ASSERT_EQ(together_a.size(), solo_a.size());
    ASSERT_EQ(together_b.size(), solo_b.size());
    for (size_t e = 0; e < solo_a.size(); ++e) {
      EXPECT_DOUBLE_EQ(together_a[e], solo_a[e]) << "stopped and resumed fold, epoch " << e + 1;
      EXPECT_DOUBLE_EQ(together_b[e], solo_b[e]) << "fold beside it, epoch " << e + 1;
    }
    EXPECT_DOUBLE_EQ(result_a->test().loss(), alone_a->test().loss());
    EXPECT_DOUBLE_EQ(result_b->test().loss(), alone_b->test().loss());
  }
}

TEST(TrainTest, CrossValidationPublishesACompleteCard) {
  TrainOptions options = Tiny(2);
  options.training.set_final_fit(true);
  auto outcome = RunCrossValidation(TinyDataset(), options, nullptr);
  ASSERT_OK(outcome);
  EXPECT_EQ(outcome->cross_validation.folds_size(), 3);
  ASSERT_TRUE(outcome->final_model.has_value());
  const v1::ModelCard& card = outcome->final_model->card;
  EXPECT_OK(ValidateCard(card));
  EXPECT_EQ(card.label_names_size(), 10);
  EXPECT_EQ(card.joint_names_size(), 31);
  EXPECT_DOUBLE_EQ(card.frame_rate(), 30);
  EXPECT_EQ(card.dataset_fingerprint(), TinyDataset().fingerprint);
  EXPECT_EQ(card.cross_validation().folds_size(), 3);
  EXPECT_EQ(card.architecture().lookahead_frames(), 121);
  EXPECT_FALSE(card.library_versions().at("libtorch").empty());
  // Every sequence is tested exactly once.
  std::vector<int> tested;
  for (const auto& f : outcome->cross_validation.folds()) tested.insert(tested.end(), f.test_sequences().begin(), f.test_sequences().end());
  EXPECT_EQ(tested, (std::vector<int>{0, 1, 2, 3, 4, 5}));
  // A temperature fitted on every held-out frame, never worse in NLL than none, in the card.
  int64_t frames = 0;
  for (const LabeledSequence& s : TinyDataset().sequences) frames += static_cast<int64_t>(s.labels.size());
  const v1::Calibration& calibration = card.cross_validation().calibration();
  EXPECT_EQ(calibration.frames(), frames);
  EXPECT_GT(calibration.temperature(), 0);
  EXPECT_LE(calibration.nll_after(), calibration.nll_before());
  EXPECT_NEAR(calibration.nll_before(), outcome->cross_validation.mean_test().loss(), 0.05)
      << "NLL at T = 1 is the test loss (over pooled frames rather than a mean of folds)";
  EXPECT_EQ(SoftmaxTemperature(card), calibration.temperature());
  EXPECT_NE(FormatCrossValidation(card.cross_validation()).find("calibration: temperature"), std::string::npos);
  auto metrics = EvaluateBundle(*outcome->final_model, TinyDataset(), {});
  ASSERT_OK(metrics);
  EXPECT_EQ(metrics->Summary().sequences, 6);
}

// --body canonical: the takes go through the cmu map, the card says so, and
// the model segments a C3D marker set as well as the BVH it was trained on.
TEST(TrainTest, CanonicalBodyModelServesAnotherRig) {
  TrainOptions options = Tiny(1);
  options.training.set_folds(2);
  options.training.set_final_fit(true);
  options.body = kCanonicalBody;
  auto outcome = RunCrossValidation(TinyDataset(), options, nullptr);
  ASSERT_OK(outcome);
  const v1::ModelCard& card = outcome->final_model->card;
  EXPECT_EQ(card.body(), kCanonicalBody);
  EXPECT_EQ(std::vector<std::string>(card.joint_names().begin(), card.joint_names().end()), CanonicalPoints());
  auto metrics = EvaluateBundle(*outcome->final_model, TinyDataset(), {});
  ASSERT_OK(metrics);
  EXPECT_EQ(metrics->Summary().sequences, 6);
  auto qualisys = ReadMotionFile(std::string(DTFCN_TEST_C3D_DIR) + "/Qualisys.c3d");
  ASSERT_OK(qualisys);
  auto servable = Servable::Create(*std::move(outcome->final_model));
  ASSERT_OK(servable);
  auto out = (*servable)->Segment(*qualisys, false);
  ASSERT_OK(out);
  EXPECT_EQ(out->skeleton_map, "qualisys");
  EXPECT_EQ(out->labels.size(), 340u);
  TrainOptions nonsense = Tiny(1);
  nonsense.body = "cmu";
  EXPECT_NE(CompleteTrainOptions(&nonsense).message().find("body must be empty"), std::string::npos);
}

// Real gait trials as training data: the two c3d.org samples (60 Hz, steps
// from their heel strikes) lose their lower body at both ends and have no arm
// markers. Training cuts the frames without data off (labels with them),
// trains with upper bodies absent, and the card says it takes that.
TEST(TrainTest, RealTrialsWithLostEndsTrainOnTheCanonicalBody) {
  const fs::path dir = fs::path(::testing::TempDir()) / "train_test_gait";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string gait = std::string(DTFCN_TEST_GAIT_DIR) + "/btkdata/";
  fs::create_symlink(gait + "c3d.org__sample04__sub_labels.c3d", dir / "a.c3d");
  fs::create_symlink(gait + "c3d.org__sample09__PlugInC3D.c3d", dir / "b.c3d");
  ASSERT_OK(WriteFileAtomically((dir / "manifest.json").string(), R"({"name": "gait", "frame_rate": 60,
      "label_names": ["standing", "left_step", "right_step"],
      "sequences": [{"motion": "a.c3d", "labels_from_events": "gait_steps"},
                    {"motion": "b.c3d", "labels_from_events": "gait_steps"}]})"));
  auto dataset = LoadDataset(dir.string());
  ASSERT_OK(dataset);
  const int64_t frames = dataset->sequences[0].motion.num_frames + dataset->sequences[1].motion.num_frames;
  TrainOptions options = Tiny(1);
  options.training.set_folds(2);
  options.training.set_final_fit(true);
  options.body = kCanonicalBody;
  auto outcome = RunCrossValidation(*dataset, options, nullptr);
  ASSERT_OK(outcome);
  const v1::ModelCard& card = outcome->final_model->card;
  EXPECT_FLOAT_EQ(card.training().upper_body_dropout(), kDefaultUpperBodyDropout);
  EXPECT_TRUE(AcceptsAbsentUpperBody(card));
  auto metrics = EvaluateBundle(*outcome->final_model, *dataset, {});
  ASSERT_OK(metrics);
  EXPECT_EQ(metrics->Summary().sequences, 2);
  EXPECT_LT(metrics->Summary().frames, frames);  // the ends without data are not scored
  EXPECT_GT(metrics->Summary().frames, frames / 2);
  // Without the dropout, a canonical model cannot take them: they give no head, no arms.
  options.training.set_upper_body_dropout(0);
  auto refused = RunCrossValidation(*dataset, options, nullptr);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("a.c3d: the take gives no chest, head"), std::string::npos)
      << refused.status();
  // And the dropout is for the canonical body only.
  TrainOptions own = Tiny(1);
  own.training.set_upper_body_dropout(0.25f);
  EXPECT_NE(CompleteTrainOptions(&own).message().find("upper_body_dropout is for the canonical body"),
            std::string::npos);
}

// A budget in seconds becomes frames at the training rate (30 Hz here) and
// the card records it; test folds are also scored at each provisional delay.
TEST(TrainTest, ALookaheadBudgetIsTrainedAndProvisionalLabelsAreScored) {
  TrainOptions options = Tiny(1);
  options.training.set_folds(2);
  options.training.set_final_fit(true);
  options.architecture.set_max_lookahead_seconds(0.5);
  for (const double delay : {0.0, 0.5, 5.0}) options.training.add_provisional_delay_seconds(delay);
  auto outcome = RunCrossValidation(TinyDataset(), options, nullptr);
  ASSERT_OK(outcome);
  const v1::ArchitectureConfig& a = outcome->final_model->card.architecture();
  EXPECT_EQ(a.max_lookahead_frames(), 15);
  EXPECT_EQ(a.lookahead_frames(), 15);
  EXPECT_EQ(a.receptive_field_frames(), 243);
  const v1::CrossValidation& cv = outcome->cross_validation;
  ASSERT_EQ(cv.mean_provisional_size(), 3);
  EXPECT_EQ(cv.mean_provisional(0).delay_frames(), 0);
  EXPECT_EQ(cv.mean_provisional(1).delay_frames(), 15);
  EXPECT_EQ(cv.mean_provisional(2).delay_frames(), 150);
  for (const v1::FoldResult& f : cv.folds()) {
    ASSERT_EQ(f.provisional_size(), 3);
    // From the lookahead on, provisional labels are the final ones.
    EXPECT_DOUBLE_EQ(f.provisional(1).test().frame_accuracy(), f.test().frame_accuracy());
    EXPECT_DOUBLE_EQ(f.provisional(2).test().edit_score(), f.test().edit_score());
    EXPECT_GT(f.provisional(0).test().frame_accuracy(), 0);
  }
  EXPECT_NE(FormatCrossValidation(cv).find(" 0.500 s      15"), std::string::npos) << FormatCrossValidation(cv);
  TrainOptions bad_delay = Tiny(1);
  bad_delay.training.add_provisional_delay_seconds(-1);
  EXPECT_NE(CompleteTrainOptions(&bad_delay).message().find("provisional_delay_seconds"), std::string::npos);
  TrainOptions tdnn = Tiny(1);
  tdnn.architecture.set_name("tdnn");
  tdnn.training.add_provisional_delay_seconds(0);
  const auto refused = RunFold(TinyDataset(), tdnn, 0, nullptr);
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(refused.status().message().find("architectures that stream"), std::string::npos) << refused.status();
}

// Every registered architecture besides the reference one (trained above)
// learns: its training loss falls over six epochs (by 3-11 % for these
// 8-channel networks). A network whose gradients do not reach its weights
// scores the same fixed data with the same weights every epoch: a ratio of 1.
TEST(TrainTest, OtherArchitecturesTrainToo) {
  for (const std::string& arch : ArchitectureNames()) {
    if (arch == kDefaultArchitecture) continue;
    TrainOptions options = Tiny(6);
    options.architecture.set_name(arch);
    options.architecture.set_channels(8);
    options.training.set_learning_rate(1e-2f);
    std::vector<double> losses;
    auto result = RunFold(TinyDataset(), options, 2, [&](const EpochReport& r) {
      losses.push_back(r.loss);
      return true;
    });
    ASSERT_OK(result) << arch;
    ASSERT_EQ(losses.size(), 6u) << arch;
    EXPECT_LT(losses.back(), 0.98 * losses.front()) << arch;
  }
}

TEST(LabelNoiseTest, FlipsExactlyTheFraction) {
  std::vector<int> labels(1000);
  for (int i = 0; i < 1000; ++i) labels[i] = (i / 100) % 10;
  const std::vector<int> noisy = ApplyLabelNoise(labels, 0.3, LabelNoise::kFrameFlips, 10, 7);
  int changed = 0;
  for (int i = 0; i < 1000; ++i) changed += noisy[i] != labels[i];
  EXPECT_EQ(changed, 300);
  EXPECT_EQ(ApplyLabelNoise(labels, 0.3, LabelNoise::kFrameFlips, 10, 7), noisy) << "deterministic";
  EXPECT_EQ(ApplyLabelNoise(labels, 0.0, LabelNoise::kFrameFlips, 10, 7), labels);
  const std::vector<int> jittered = ApplyLabelNoise(labels, 0.5, LabelNoise::kBoundaryJitter, 10, 7);
  // Jitter keeps the run structure: same number of runs, only boundaries move.
  EXPECT_EQ(FramesToSegments(jittered).size(), FramesToSegments(labels).size());
  EXPECT_NE(jittered, labels);
}

TEST(TrainTest, ATrainingRateOverTwentyTimesTheDatasetsIsRefused) {
  TrainOptions options = Tiny(1);
  options.frame_rate = 30 * kMaxUpsampling + 1;  // the dataset is at 30 Hz
  auto result = RunFold(TinyDataset(), options, 0, nullptr);
  EXPECT_EQ(result.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(result.status().message().find("seq_000.bvh: frame rate 30 Hz is too low for a model at 601 Hz"),
            std::string::npos)
      << result.status();
}

// training.crop_share: that share of the takes trains on a window of half
// to all of its frames, anywhere in it; the rest whole.
TEST(TrainTest, CroppedTakesAreWindowsOfAtLeastHalfTheirFrames) {
  Rng rng(7);
  int cropped = 0, starts_inside = 0;
  for (int i = 0; i < 2000; ++i) {
    const FrameWindow w = TrainingWindow(101, 0.5, rng);
    ASSERT_GE(w.first, 0);
    ASSERT_GE(w.frames, 51);
    ASSERT_LE(w.first + w.frames, 101);
    cropped += w.frames < 101;
    starts_inside += w.first > 0;
  }
  EXPECT_NEAR(cropped, 1000, 120) << "about half the draws are cut";
  EXPECT_GT(starts_inside, 500) << "windows start anywhere, not only at frame 0";
  for (int i = 0; i < 100; ++i) {
    const FrameWindow whole = TrainingWindow(101, 0.0, rng);
    EXPECT_EQ(whole.first, 0);
    EXPECT_EQ(whole.frames, 101);
  }
  TrainOptions bad;
  bad.training.set_crop_share(1.5f);
  EXPECT_NE(CompleteTrainOptions(&bad).message().find("training.crop_share must be in [0, 1], got 1.5"),
            std::string::npos);
}

TEST(TrainOptionsTest, NonsenseIsRefusedByField) {
  TrainOptions o;
  o.training.set_learning_rate(-1);
  EXPECT_NE(CompleteTrainOptions(&o).message().find("learning_rate"), std::string::npos);
  TrainOptions f;
  f.training.set_folds(1);
  EXPECT_NE(CompleteTrainOptions(&f).message().find("folds"), std::string::npos);
  TrainOptions ok;
  ASSERT_OK(CompleteTrainOptions(&ok));
  EXPECT_EQ(ok.training.epochs(), 100);
  EXPECT_EQ(ok.training.folds(), 7);
}

}  // namespace
}  // namespace dtfcn

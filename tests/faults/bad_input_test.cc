// The catalogue of bad inputs in tests/README.md, checked against the real
// services: each case is sent to dtfcn-server or dtfcn-trainer, its status
// code and a part of its message are asserted, and the test prints the case
// as a table row ("| input | CODE | message |"), so the README table is
//   build/tests/faults/bad_input_test | grep '^| '
#include <signal.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <thread>

#include "dtfcn/v1/segmenter.grpc.pb.h"
#include "dtfcn/v1/trainer.grpc.pb.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "model/encode/body.h"
#include "model/io/kinematics.h"
#include "model/package/package.h"
#include "model/util/file_util.h"
#include "server/common/status_util.h"
#include "tests/integration/server_process.h"
#include "tests/unit/status_testing.h"
#include "tests/unit/test_models.h"

namespace dtfcn {
namespace {

namespace fs = std::filesystem;

// Asserts the outcome of one case and prints its table row.
void Expect(const std::string& input, const grpc::Status& s, grpc::StatusCode code, const std::string& part) {
  EXPECT_EQ(s.error_code(), code) << input << ": " << s.error_message();
  EXPECT_NE(s.error_message().find(part), std::string::npos) << input << ": " << s.error_message();
  std::string message = s.error_message();
  for (char& c : message) {
    if (c == '|' || c == '\n') c = ' ';
  }
  if (message.size() > 160) message = message.substr(0, 157) + "...";
  std::printf("| %s | %s | `%s` |\n", input.c_str(), server::CodeName(s.error_code()).c_str(), message.c_str());
}

class BadInputTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::path(::testing::TempDir()) / "bad_input_test");
    fs::remove_all(*dir_);
    ModelBundle bundle = testing::TinyCmuModel();
    ASSERT_OK(PublishPackage((*dir_ / "repo" / "walker").string(), bundle).status());
    // A canonical-body model trained on whole bodies only (no training.upper_body_dropout).
    ModelBundle whole = testing::TinyCmuModel({.body = kCanonicalBody});
    ASSERT_OK(PublishPackage((*dir_ / "repo" / "wholebody").string(), whole).status());
    server_ = new testing::ServerProcess({DTFCN_SERVER_BINARY, "--model_repository", (*dir_ / "repo").string(),
                                          "--port", "0", "--metrics_port", "0", "--max_frames", "4000",
                                          "--max_message_mb", "4", "--deadlock_detection"});
    ASSERT_TRUE(server_->started()) << server_->output();
    const std::string synth = std::string(DTFCN_CLI_BINARY) + " synth --out " + (*dir_ / "data" / "small").string() +
                              " --sequences 4 --seed 3 --min_frames 200 --max_frames 260 >/dev/null";
    ASSERT_EQ(std::system(synth.c_str()), 0);
    ASSERT_OK(WriteFileAtomically((*dir_ / "token").string(), "s3cret\n"));
    trainer_ = new testing::ServerProcess({DTFCN_TRAINER_BINARY, "--data_root", (*dir_ / "data").string(),
                                           "--model_repository", (*dir_ / "repo").string(), "--state_dir",
                                           (*dir_ / "state").string(), "--port", "0", "--metrics_port", "0",
                                           "--auth_token_file", (*dir_ / "token").string(), "--deadlock_detection"});
    ASSERT_TRUE(trainer_->started()) << trainer_->output();
  }
  static void TearDownTestSuite() {
    delete server_;
    delete trainer_;
    fs::remove_all(*dir_);
    delete dir_;
  }
  void SetUp() override {
    grpc::ChannelArguments args;
    args.SetMaxSendMessageSize(64 << 20);
    segmenter_ = v1::Segmenter::NewStub(
        grpc::CreateCustomChannel(server_->address(), grpc::InsecureChannelCredentials(), args));
    trainer_stub_ = v1::Trainer::NewStub(grpc::CreateChannel(trainer_->address(), grpc::InsecureChannelCredentials()));
    auto motion = ReadMotionFromBvhFile(DTFCN_CMU_BVH("01_01.bvh"));
    ASSERT_OK(motion);
    take_ = *std::move(motion);
  }

  grpc::Status Segment(const v1::SegmentRequest& request) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    v1::SegmentResponse response;
    return segmenter_->Segment(&ctx, request, &response);
  }
  // The first `frames` frames of 01_01 as packed positions.
  v1::SegmentRequest Packed(int64_t frames) const {
    v1::SegmentRequest r;
    r.set_model("walker");
    for (const std::string& j : take_.joint_names) r.mutable_motion()->add_joint_names(j);
    r.mutable_motion()->set_frame_rate(120);
    const int64_t n = std::min(frames, take_.num_frames);
    r.mutable_motion()->mutable_positions()->Assign(take_.positions.begin(), take_.positions.begin() + n * 93);
    while (r.motion().positions_size() < frames * 93) {
      r.mutable_motion()->add_positions(r.motion().positions(r.motion().positions_size() - 93 * n));
    }
    return r;
  }
  static v1::SegmentRequest Bvh(const std::string& text) {
    v1::SegmentRequest r;
    r.set_model("walker");
    r.mutable_motion()->set_bvh(text);
    r.mutable_motion()->set_name("take.bvh");
    return r;
  }
  // A real C3D file from tests/data/mocap (c3d/ by default) as the request's motion.
  static v1::SegmentRequest C3d(const std::string& file, const std::string& dir = DTFCN_TEST_C3D_DIR) {
    v1::SegmentRequest r;
    r.set_model("walker");
    auto bytes = ReadFile(dir + "/" + file);
    EXPECT_TRUE(bytes.ok()) << bytes.status();
    r.mutable_motion()->set_c3d(bytes.ok() ? *bytes : "");
    r.mutable_motion()->set_name(file);
    return r;
  }
  // Sends `messages` on one StreamSegment call and returns how it ended.
  grpc::Status Stream(const std::vector<v1::StreamSegmentRequest>& messages) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    auto stream = segmenter_->StreamSegment(&ctx);
    for (const auto& m : messages) {
      if (!stream->Write(m)) break;
    }
    stream->WritesDone();
    v1::StreamSegmentResponse r;
    while (stream->Read(&r)) {
    }
    return stream->Finish();
  }
  v1::StreamSegmentRequest Config() const {
    v1::StreamSegmentRequest m;
    m.mutable_config()->set_model("walker");
    for (const std::string& j : take_.joint_names) m.mutable_config()->add_joint_names(j);
    m.mutable_config()->set_frame_rate(120);
    return m;
  }
  v1::StreamSegmentRequest Chunk(int64_t first, int64_t frames) const {
    v1::StreamSegmentRequest m;
    m.mutable_frames()->set_first_frame(first);
    m.mutable_frames()->mutable_positions()->Assign(take_.positions.begin() + first * 93,
                                                    take_.positions.begin() + (first + frames) * 93);
    return m;
  }
  grpc::Status Submit(const v1::JobSpec& spec, const std::string& token = "s3cret") {
    grpc::ClientContext ctx;
    if (!token.empty()) ctx.AddMetadata("authorization", "Bearer " + token);
    v1::SubmitJobRequest request;
    *request.mutable_spec() = spec;
    v1::Job job;
    return trainer_stub_->SubmitJob(&ctx, request, &job);
  }
  // An upload of empty files at `paths` (a manifest among them): how it ended.
  grpc::Status Upload(const std::vector<std::string>& paths) {
    grpc::ClientContext ctx;
    ctx.AddMetadata("authorization", "Bearer s3cret");
    v1::Dataset dataset;
    auto writer = trainer_stub_->UploadDataset(&ctx, &dataset);
    v1::UploadDatasetRequest header;
    header.mutable_header()->set_name("uploaded");
    for (const std::string& path : paths) {
      v1::DatasetFile* f = header.mutable_header()->add_files();
      f->set_path(path);
      f->set_sha256("e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");  // of no bytes
    }
    writer->Write(header);
    writer->WritesDone();
    return writer->Finish();
  }
  static v1::JobSpec Spec() {
    v1::JobSpec spec;
    spec.set_dataset("small");
    spec.set_model_name("walker");
    spec.mutable_training()->set_folds(2);
    spec.mutable_training()->set_epochs(1);
    return spec;
  }

  static fs::path* dir_;
  static testing::ServerProcess* server_;
  static testing::ServerProcess* trainer_;
  std::unique_ptr<v1::Segmenter::Stub> segmenter_;
  std::unique_ptr<v1::Trainer::Stub> trainer_stub_;
  Motion take_;
};
fs::path* BadInputTest::dir_ = nullptr;
testing::ServerProcess* BadInputTest::server_ = nullptr;
testing::ServerProcess* BadInputTest::trainer_ = nullptr;

using grpc::StatusCode;

TEST_F(BadInputTest, Segment) {
  v1::SegmentRequest r = Packed(100);
  r.set_model("runner");
  Expect("Segment: unknown model", Segment(r), StatusCode::NOT_FOUND, "runner");
  r = Packed(100);
  r.set_version(99);
  Expect("Segment: unknown version", Segment(r), StatusCode::NOT_FOUND, "99");
  r = Packed(100);
  r.clear_motion();
  Expect("Segment: no motion", Segment(r), StatusCode::INVALID_ARGUMENT, "joint_names");
  Expect("Segment: BVH bytes that are not BVH", Segment(Bvh("hello")), StatusCode::INVALID_ARGUMENT, "take.bvh:1:1");
  Expect("Segment: BVH cut off in the hierarchy", Segment(Bvh("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n}\n")),
         StatusCode::INVALID_ARGUMENT, "take.bvh:5:1");
  const std::string one_joint = "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n"
                                " End Site\n {\n  OFFSET 0 1 0\n }\n}\nMOTION\n";
  Expect("Segment: BVH with `nan` in a frame", Segment(Bvh(one_joint + "Frames: 1\nFrame Time: 0.01\n0 nan 0\n")),
         StatusCode::INVALID_ARGUMENT, "frame 0");
  Expect("Segment: BVH with no frame rows", Segment(Bvh(one_joint + "Frames: 0\nFrame Time: 0.01\n")),
         StatusCode::INVALID_ARGUMENT, "take.bvh: the BVH has no frame rows");
  Expect("Segment: BVH with its frame rows on the Frame Time line",
         Segment(Bvh(one_joint + "Frames: 1\nFrame Time: 0.01 0 1 0\n")), StatusCode::INVALID_ARGUMENT,
         "take.bvh:13:18: unexpected text after the frame time");
  Expect("Segment: BVH declaring 99999999999 frames", Segment(Bvh(one_joint + "Frames: 99999999999\nFrame Time: 0.01\n")),
         StatusCode::RESOURCE_EXHAUSTED, "take.bvh:12");
  // Resampled to the model's 60 Hz, this take would be 6e13 frames (it crashed the server with bad_alloc).
  Expect("Segment: BVH with `Frame Time: 1e12`",
         Segment(Bvh(one_joint + "Frames: 2\nFrame Time: 1e12\n0 0 0\n0 1 0\n")), StatusCode::INVALID_ARGUMENT,
         "frame rate 1e-12 Hz is too low for a model at 60 Hz");
  Expect("Segment: BVH of another skeleton (Boxing_Toes.bvh)",
         [&] {
           v1::SegmentRequest b = Bvh(*ReadFile(DTFCN_CMU_BVH("Boxing_Toes.bvh")));
           return Segment(b);
         }(),
         StatusCode::INVALID_ARGUMENT, "lacks");
  r = Packed(10);
  r.mutable_motion()->mutable_positions()->RemoveLast();
  Expect("Segment: positions not a multiple of joints x 3", Segment(r), StatusCode::INVALID_ARGUMENT, "multiple");
  r = Packed(10);
  r.mutable_motion()->set_positions(17, std::numeric_limits<float>::quiet_NaN());
  Expect("Segment: NaN in positions", Segment(r), StatusCode::INVALID_ARGUMENT, "non-finite");
  r = Packed(10);
  r.mutable_motion()->set_positions(4, 7.3e31f);  // its features would overflow float
  Expect("Segment: a position of 7.3e31", Segment(r), StatusCode::INVALID_ARGUMENT,
         "position 7.3e+31 at frame 0, joint 'LHipJoint', axis Y is beyond ±1e+07");
  Expect("Segment: BVH with a root offset of 1e30",
         Segment(Bvh("HIERARCHY\nROOT Hips\n{\n OFFSET 1e30 0 0\n CHANNELS 3 Xposition Yposition Zposition\n"
                     " End Site\n {\n  OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.01\n0 0 0\n")),
         StatusCode::INVALID_ARGUMENT, "take.bvh: position 1e+30 at frame 0, joint 'Hips', axis X is beyond");
  r = Packed(10);
  r.mutable_motion()->set_joint_names(3, "LeftKnee");
  Expect("Segment: a joint renamed (model joint missing)", Segment(r), StatusCode::INVALID_ARGUMENT, "LeftLeg");
  r = Packed(10);
  r.mutable_motion()->set_frame_rate(0);
  Expect("Segment: frame_rate 0", Segment(r), StatusCode::INVALID_ARGUMENT, "frame_rate must be a positive");
  Expect("Segment: 5000 frames (server --max_frames 4000)", Segment(Packed(5000)), StatusCode::RESOURCE_EXHAUSTED,
         "4000");
  r = Packed(3000);
  r.mutable_motion()->set_frame_rate(8);
  Expect("Segment: 3000 frames at 8 Hz, 22493 at the model's 60 Hz (server --max_frames 4000)", Segment(r),
         StatusCode::RESOURCE_EXHAUSTED, "motion is 22493 frames at the model's 60 Hz (3000 at 8 Hz)");
  r = Packed(10);
  r.mutable_motion()->set_bvh("HIERARCHY");
  Expect("Segment: both BVH bytes and positions", Segment(r), StatusCode::INVALID_ARGUMENT, "set one of bvh, c3d");
  r = C3d("Optotrak.c3d");
  Expect("Segment: a truncated C3D (Optotrak.c3d)", Segment(r), StatusCode::INVALID_ARGUMENT,
         "Optotrak.c3d: truncated: the header promises 1149 frames (1..1149) but the data section holds 29");
  r.mutable_motion()->set_bvh("HIERARCHY");
  Expect("Segment: both C3D and BVH bytes", Segment(r), StatusCode::INVALID_ARGUMENT, "set one of bvh, c3d");
  r = C3d("Qualisys.c3d");
  r.mutable_motion()->mutable_c3d()->resize(600);
  Expect("Segment: a C3D cut inside its parameter section", Segment(r), StatusCode::INVALID_ARGUMENT,
         "Qualisys.c3d: byte");
  r = C3d("Qualisys.c3d");
  (*r.mutable_motion()->mutable_c3d())[1] = 'x';
  Expect("Segment: bytes that are not a C3D file", Segment(r), StatusCode::INVALID_ARGUMENT, "not a C3D file");
  r = C3d("btkdata/PiG__PiG_Motion3_FF.c3d", DTFCN_TEST_GAIT_DIR);
  r.set_model("wholebody");
  Expect("Segment: a lower-body trial (PiG_Motion3_FF.c3d) to a canonical model trained on whole bodies only", Segment(r),
         StatusCode::INVALID_ARGUMENT, "the take gives no chest, neck, head, left_shoulder");
  r = C3d("Vicon.c3d");
  r.set_model("wholebody");
  Expect("Segment: an upper-body marker set (Vicon.c3d) to a canonical-body model", Segment(r),
         StatusCode::INVALID_ARGUMENT, "no built-in skeleton map fits the rig's");
  r = C3d("Qualisys.c3d");
  r.set_model("wholebody");
  r.set_skeleton_map("pelvis = L_IAS R_IAS |\n");
  Expect("Segment: a skeleton map with an empty formula after a bar", Segment(r), StatusCode::INVALID_ARGUMENT,
         "skeleton_map:1: 'pelvis': formula 2 of 2 has no names");
  r.set_skeleton_map("pelvis = L_IAS\nleft_hip = L_FTC\n");
  Expect("Segment: a skeleton map without the whole lower body", Segment(r), StatusCode::INVALID_ARGUMENT,
         "the map does not give right_hip, left_knee");
  // CMU's own format: the take needs its skeleton, and each names its line.
  const std::string cmu = std::string(DTFCN_TEST_CMU_DIR) + "/amc/";
  r = v1::SegmentRequest();
  r.set_model("wholebody");
  r.mutable_motion()->set_name("take.amc");
  r.mutable_motion()->set_amc(*ReadFile(cmu + "13_11_forward_jump.amc"));
  Expect("Segment: an AMC take without its ASF", Segment(r), StatusCode::INVALID_ARGUMENT,
         "motion.amc needs motion.asf");
  r.mutable_motion()->set_asf(*ReadFile(cmu + "13.asf"));
  ASSERT_TRUE(Segment(r).ok()) << Segment(r).error_message();
  r.mutable_motion()->set_amc(":FULLY-SPECIFIED\n1\nroot 0 0 0 0 0 0\nleftknee 1\n");
  Expect("Segment: an AMC naming a bone its ASF lacks", Segment(r), StatusCode::INVALID_ARGUMENT,
         "take.amc:4: bone 'leftknee' is not in the skeleton");
  r.mutable_motion()->set_amc(*ReadFile(cmu + "13_11_forward_jump.amc"));
  r.mutable_motion()->set_asf("  :bonedata\n");
  Expect("Segment: an ASF whose :bonedata is empty", Segment(r), StatusCode::INVALID_ARGUMENT,
         "take.amc (motion.asf):1: the ASF has no :hierarchy section");
  r = Packed(10);
  for (int j = 0; j < r.motion().joint_names_size(); ++j) r.mutable_motion()->add_joint_parents(j - 1);
  r.mutable_motion()->set_joint_parents(0, 5);
  Expect("Segment: joint_parents in a cycle", Segment(r), StatusCode::INVALID_ARGUMENT,
         "motion.joint_parents: joint 'Hips' is its own ancestor");
  Expect("Segment: 8 MB message (server --max_message_mb 4)", Segment(Packed(22000)), StatusCode::RESOURCE_EXHAUSTED,
         "larger than max");
}

TEST_F(BadInputTest, StreamSegment) {
  Expect("StreamSegment: frames before a config", Stream({Chunk(0, 4)}), StatusCode::INVALID_ARGUMENT, "config");
  v1::StreamSegmentRequest c = Config();
  c.mutable_config()->set_model("runner");
  Expect("StreamSegment: config for an unknown model", Stream({c}), StatusCode::NOT_FOUND, "runner");
  c = Config();
  c.mutable_config()->set_joint_names(0, "Pelvis");
  Expect("StreamSegment: config lacking a model joint", Stream({c}), StatusCode::INVALID_ARGUMENT, "Hips");
  c = Config();
  c.mutable_config()->set_model("wholebody");
  for (int j = 0; j < c.config().joint_names_size(); ++j) c.mutable_config()->add_joint_parents(j == 0 ? 3 : j - 1);
  Expect("StreamSegment: joint_parents in a cycle", Stream({c}), StatusCode::INVALID_ARGUMENT,
         "config.joint_parents: joint 'Hips' is its own ancestor");
  c = Config();
  c.mutable_config()->set_frame_rate(-120);
  Expect("StreamSegment: negative frame_rate", Stream({c}), StatusCode::INVALID_ARGUMENT, "frame_rate");
  c.mutable_config()->set_frame_rate(1);
  Expect("StreamSegment: frame_rate 1 Hz for a 60 Hz model", Stream({c}), StatusCode::INVALID_ARGUMENT,
         "config.frame_rate: frame rate 1 Hz is too low for a model at 60 Hz: at least 3 Hz");
  v1::StreamSegmentRequest legs = Config();
  legs.mutable_config()->set_model("wholebody");
  legs.mutable_config()->clear_joint_names();
  for (const char* m : {"LASI", "RASI", "LPSI", "RPSI", "LKNE", "RKNE", "LANK", "RANK", "LTOE", "RTOE"}) {
    legs.mutable_config()->add_joint_names(m);
  }
  Expect("StreamSegment: a lower-body rig to a canonical model trained on whole bodies only", Stream({legs}),
         StatusCode::INVALID_ARGUMENT, "config.joint_names give no chest, neck, head");
  Expect("StreamSegment: a second config", Stream({Config(), Chunk(0, 4), Config()}), StatusCode::INVALID_ARGUMENT,
         "config");
  Expect("StreamSegment: chunk out of order (gap)", Stream({Config(), Chunk(0, 4), Chunk(8, 4)}),
         StatusCode::INVALID_ARGUMENT, "expected frame 4");
  Expect("StreamSegment: chunk sent twice", Stream({Config(), Chunk(0, 4), Chunk(0, 4)}), StatusCode::INVALID_ARGUMENT,
         "expected frame 4");
  v1::StreamSegmentRequest ragged = Chunk(0, 4);
  ragged.mutable_frames()->mutable_positions()->RemoveLast();
  Expect("StreamSegment: ragged chunk", Stream({Config(), ragged}), StatusCode::INVALID_ARGUMENT, "multiple");
  v1::StreamSegmentRequest nan = Chunk(0, 4);
  nan.mutable_frames()->set_positions(100, std::numeric_limits<float>::infinity());
  Expect("StreamSegment: infinite position", Stream({Config(), nan}), StatusCode::INVALID_ARGUMENT,
         "non-finite position in frame 1, joint 2");
  v1::StreamSegmentRequest far = Chunk(0, 4);
  far.mutable_frames()->set_positions(100, -2e9f);
  Expect("StreamSegment: a position of -2e9", Stream({Config(), far}), StatusCode::INVALID_ARGUMENT,
         "position -2e+09 in frame 1, joint 2 is beyond ±1e+07");
}

TEST_F(BadInputTest, Trainer) {
  Expect("SubmitJob: no bearer token", Submit(Spec(), ""), StatusCode::UNAUTHENTICATED, "token");
  Expect("SubmitJob: wrong bearer token", Submit(Spec(), "guess"), StatusCode::UNAUTHENTICATED, "token");
  v1::JobSpec spec = Spec();
  spec.set_dataset("../small");
  Expect("SubmitJob: dataset `../small`", Submit(spec), StatusCode::INVALID_ARGUMENT, "spec.dataset");
  spec.set_dataset((*dir_ / "data" / "small").string());
  Expect("SubmitJob: dataset as an absolute path", Submit(spec), StatusCode::INVALID_ARGUMENT, "spec.dataset");
  fs::create_directory_symlink(*dir_ / "data" / "small", *dir_ / "outside");
  fs::create_directory_symlink(*dir_ / "outside", *dir_ / "data" / "link");
  spec.set_dataset("link");
  // What counts is where a link ends: back inside the root is fine, outside is not.
  const grpc::Status inside = Submit(spec);
  EXPECT_TRUE(inside.ok()) << inside.error_message();
  fs::remove(*dir_ / "data" / "link");
  const fs::path elsewhere = fs::path(::testing::TempDir()) / "bad_input_test_elsewhere";
  fs::remove_all(elsewhere);
  fs::copy(*dir_ / "data" / "small", elsewhere, fs::copy_options::recursive);
  fs::create_directory_symlink(elsewhere, *dir_ / "data" / "link");
  Expect("SubmitJob: dataset folder a symlink out of the data root", Submit(spec), StatusCode::PERMISSION_DENIED,
         "outside the trainer's data root");
  fs::remove(*dir_ / "data" / "link");
  fs::remove(*dir_ / "outside");
  fs::remove_all(elsewhere);
  spec = Spec();
  spec.set_dataset("nothing_here");
  Expect("SubmitJob: unknown dataset", Submit(spec), StatusCode::NOT_FOUND, "nothing_here");
  spec = Spec();
  spec.set_model_name("a/b");
  Expect("SubmitJob: model name with `/`", Submit(spec), StatusCode::INVALID_ARGUMENT, "spec.model_name");
  spec = Spec();
  spec.mutable_architecture()->set_name("transformer");
  Expect("SubmitJob: unknown architecture", Submit(spec), StatusCode::INVALID_ARGUMENT, "transformer");
  spec = Spec();
  spec.mutable_training()->set_folds(9);
  Expect("SubmitJob: more folds than sequences", Submit(spec), StatusCode::INVALID_ARGUMENT, "fewer than");
  spec = Spec();
  spec.mutable_training()->set_epochs(-3);
  Expect("SubmitJob: negative epochs", Submit(spec), StatusCode::INVALID_ARGUMENT, "epochs");
  grpc::ClientContext ctx;
  v1::GetJobRequest unknown;
  unknown.set_id("job-none");
  v1::Job job;
  Expect("GetJob: unknown id", trainer_stub_->GetJob(&ctx, unknown, &job), StatusCode::NOT_FOUND, "job-none");
}

TEST_F(BadInputTest, UploadDataset) {
  using grpc::StatusCode;
  Expect("UploadDataset: `a` and `a/b` (a file and a folder of one name)", Upload({"manifest.json", "a", "a/b"}),
         StatusCode::INVALID_ARGUMENT, "header.files[1].path 'a' is a file, but header.files[2].path 'a/b'");
  Expect("UploadDataset: one path twice", Upload({"manifest.json", "a.bvh", "a.bvh"}), StatusCode::INVALID_ARGUMENT,
         "listed twice");
  for (const char* path : {"./a.bvh", "takes//a.bvh", "takes/./a.bvh", "takes/"}) {
    Expect(std::string("UploadDataset: path `") + path + "`", Upload({"manifest.json", path}),
           StatusCode::INVALID_ARGUMENT, "joined by single '/'");
  }
  // Every refused upload left nothing under the data root.
  for (const std::string& name : SubfolderNames((*dir_ / "data").string())) {
    EXPECT_FALSE(name.starts_with(".upload-")) << name;
  }
  EXPECT_FALSE(fs::exists(*dir_ / "data" / "uploaded"));
}

}  // namespace
}  // namespace dtfcn

// Malformed BVH input: every case is INVALID_ARGUMENT (RESOURCE_EXHAUSTED for
// sizes over a limit) with a message naming the source, line and column, and
// what was expected. None may crash.
#include <string>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"
#include "gtest/gtest.h"
#include "model/io/bvh.h"
#include "tests/unit/bvh_samples.h"

namespace dtfcn {
namespace {

constexpr const char* kValid = kTwoJointBvh;  // the file each case breaks

std::string Replace(absl::string_view from, absl::string_view to) {
  std::string text = kValid;
  const size_t at = text.find(std::string(from));
  EXPECT_NE(at, std::string::npos) << from;
  text.replace(at, from.size(), std::string(to));
  return text;
}

struct BadCase {
  const char* name;
  std::string text;
  const char* message;   // substring of the error
  const char* location;  // "line:col" expected after "bad.bvh:", or "" to skip
  BvhReadOptions options = {};
  absl::StatusCode code = absl::StatusCode::kInvalidArgument;  // sizes over a limit: kResourceExhausted
};

constexpr absl::StatusCode kLimit = absl::StatusCode::kResourceExhausted;

void PrintTo(const BadCase& c, std::ostream* os) { *os << c.name; }

class BvhMalformedTest : public ::testing::TestWithParam<BadCase> {};

TEST_P(BvhMalformedTest, RefusedWithClearError) {
  const BadCase& c = GetParam();
  auto clip = ParseBvh(c.text, "bad.bvh", c.options);
  ASSERT_FALSE(clip.ok()) << c.name;
  EXPECT_EQ(clip.status().code(), c.code);
  const std::string message(clip.status().message());
  EXPECT_NE(message.find(c.message), std::string::npos) << "got: " << message;
  EXPECT_EQ(message.rfind("bad.bvh:", 0), 0u) << message;
  if (*c.location) {
    EXPECT_EQ(message.rfind(absl::StrCat("bad.bvh:", c.location, ":"), 0), 0u) << message;
  }
}

std::string Nested(int depth) {
  std::string text = "HIERARCHY\n";
  for (int i = 0; i < depth; ++i) {
    absl::StrAppend(&text, i == 0 ? "ROOT" : "JOINT", " j", i, "\n{\nOFFSET 0 1 0\nCHANNELS 0\n");
  }
  for (int i = 0; i < depth; ++i) text += "}\n";
  return text + "MOTION\nFrames: 0\nFrame Time: 0.01\n";
}

INSTANTIATE_TEST_SUITE_P(
    Cases, BvhMalformedTest,
    ::testing::Values(
        BadCase{"Empty", "", "expected 'HIERARCHY', got end of file", "1:1"},
        BadCase{"NotBvh", "<?xml version='1.0'?>", "expected 'HIERARCHY'", "1:1"},
        BadCase{"TruncatedHierarchy", std::string(kValid).substr(0, 120), "got end of file", ""},
        BadCase{"TruncatedRow", std::string(kValid).substr(0, std::string(kValid).size() - 6),
                "frame 1 has 6 values, expected 9", "20:1"},
        BadCase{"RowWithTooManyValues", Replace("4 5 6 0 0 0 0 0 0", "4 5 6 0 0 0 0 0 0 7"),
                "frame 1 has more than 9 values", "20:19"},
        BadCase{"UnknownChannel", Replace("Zrotation Xrotation Yrotation\n    End", "Zrotation Wrotation Yrotation\n    End"),
                "unknown channel name in joint 'Chest'", "9:26"},
        BadCase{"NanValue", Replace("4 5 6", "4 nan 6"), "non-finite value in frame 1, channel 1", "20:3"},
        BadCase{"InfValue", Replace("4 5 6", "4 5 inf"), "non-finite value in frame 1", "20:5"},
        BadCase{"HugeValueOverflowsFloat", Replace("4 5 6", "4 5 1e99"), "expected a number in frame 1", "20:5"},
        BadCase{"InfOffset", Replace("OFFSET 0 1 0\n    CHANNELS", "OFFSET 0 inf 0\n    CHANNELS"),
                "OFFSET Y value is not finite", "8:14"},
        BadCase{"TextInRow", Replace("4 5 6", "4 five 6"), "expected a number in frame 1, got 'five'", "20:3"},
        BadCase{"MissingMotion", std::string(kValid).substr(0, std::string(kValid).find("MOTION")),
                "expected 'ROOT' or 'MOTION', got end of file", ""},
        BadCase{"NegativeFrameTime", Replace("Frame Time: 0.0333333", "Frame Time: -0.01"),
                "frame time must be positive", "18:13"},
        BadCase{"ZeroFrameTime", Replace("Frame Time: 0.0333333", "Frame Time: 0"),
                "frame time must be positive", ""},
        BadCase{"MissingFrameTime", Replace("Frame Time: 0.0333333", "Frame Rate: 30"), "expected 'Time:'", "18:7"},
        // Found by request_fuzzer: rows run on after the frame time were skipped with its line.
        BadCase{"RowsOnTheFrameTimeLine", Replace("Frame Time: 0.0333333\n", "Frame Time: 0.0333333 "),
                "unexpected text after the frame time, got '1 2 3", "18:23"},
        BadCase{"NegativeFrames", Replace("Frames: 2", "Frames: -3"), "non-negative frame count", "17:9"},
        BadCase{"DuplicateJoint", Replace("JOINT Chest", "JOINT Hips"), "duplicate joint name 'Hips'", "6:9"},
        BadCase{"AbsurdFrameCount", Replace("Frames: 2", "Frames: 99999999999"),
                "exceeds the limit of 16777216 frames", "17:9", {}, kLimit},
        BadCase{"AbsurdValueCount", Replace("Frames: 2", "Frames: 1000"), "exceeds the limit of 100 values", "",
                BvhReadOptions{.max_values = 100}, kLimit},
        BadCase{"HeaderOverFrameLimit", kValid, "Frames: 2 exceeds the limit of 1 frames", "17:9",
                BvhReadOptions{.max_frames = 1}, kLimit},
        BadCase{"RowsOverFrameLimit", Replace("Frames: 2", "Frames: 1"), "more than 1 frames", "20:1",
                BvhReadOptions{.max_frames = 1}, kLimit},
        BadCase{"ChannelCountTooLarge", Replace("CHANNELS 3", "CHANNELS 7"), "channel count must be 0..6", "9:14"},
        BadCase{"ChannelCountNotNumber", Replace("CHANNELS 3", "CHANNELS three"), "expected channel count", "9:14"},
        BadCase{"ChannelListedTwice", Replace("CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 3 Zrotation Zrotation Yrotation"),
                "channel Zrotation listed twice in joint 'Chest'", "9:26"},
        BadCase{"MissingOffset", Replace("    OFFSET 0 1 0\n    CHANNELS 3", "    CHANNELS 3"),
                "joint 'Chest' has no OFFSET", ""},
        BadCase{"MissingChannels", Replace("    CHANNELS 3 Zrotation Xrotation Yrotation\n", ""),
                "joint 'Chest' has no CHANNELS", ""},
        BadCase{"UnexpectedKeyword", Replace("JOINT Chest", "BONE Chest"),
                "expected OFFSET, CHANNELS, JOINT, End Site or '}' in joint 'Hips', got 'BONE'", "6:3"},
        BadCase{"EndSiteWithoutOffset", Replace("      OFFSET 0 1 0\n    }", "    }"), "expected 'OFFSET', got '}'", ""},
        BadCase{"OffsetWithTwoValues", Replace("OFFSET 0 1 0\n    CHANNELS", "OFFSET 0 1\n    CHANNELS"),
                "expected OFFSET Z value, got 'CHANNELS'", "9:5"},
        BadCase{"BraceInJointName", Replace("JOINT Chest", "JOINT Ch{est"), "joint name 'Ch{est' contains a brace", "6:9"},
        BadCase{"EmptyJointName", Replace("JOINT Chest", "JOINT"), "expected a joint name", ""},
        BadCase{"TooDeep", Nested(200), "hierarchy deeper than 128 joints", "", {}, kLimit},
        BadCase{"TooManyJoints", kValid, "more than 1 joints", "6:9", BvhReadOptions{.max_joints = 1}, kLimit}),
    [](const auto& info) { return std::string(info.param.name); });

TEST(BvhMalformedTest, DeepButAllowedHierarchyParses) {
  auto clip = ParseBvh(Nested(100), "deep.bvh");
  ASSERT_TRUE(clip.ok()) << clip.status();
  EXPECT_EQ(clip->skeleton.joints.size(), 100u);
}

}  // namespace
}  // namespace dtfcn

// The C3D reader against the real files in tests/data/mocap: the three of
// c3d/ (every figure SOURCE.md lists) and the gait trials of gait/ (every
// event EVENTS.csv lists, model outputs apart from markers); DEC /
// big-endian / integer copies written and read back, every EVENT:TIMES
// layout, gap filling, and malformed input.
#include "model/io/c3d.h"

#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <string>


#include "gtest/gtest.h"
#include "model/io/dataset.h"
#include "model/io/gait.h"
#include "model/util/file_util.h"
#include "tests/unit/events_csv.h"
#include "tests/unit/status_testing.h"

namespace dtfcn {
namespace {

std::string C3dPath(const std::string& name) { return std::string(DTFCN_TEST_C3D_DIR) + "/" + name; }

C3dFile ReadOrDie(const std::string& name, C3dReadOptions options = {}) {
  auto file = ReadC3dFile(C3dPath(name), options);
  EXPECT_TRUE(file.ok()) << file.status();
  return file.ok() ? *std::move(file) : C3dFile{};
}

int CountMissing(const C3dFile& file) {
  int missing = 0;
  for (size_t i = 0; i < file.points.size(); i += 3) missing += std::isnan(file.points[i]);
  return missing;
}

// Little-endian reads straight from the bytes, independent of the reader.
uint16_t Le16(const std::string& b, size_t at) {
  return static_cast<uint16_t>(uint8_t(b[at]) | uint8_t(b[at + 1]) << 8);
}
float LeFloat(const std::string& b, size_t at) {
  float v;
  std::memcpy(&v, b.data() + at, 4);  // the test machine is little-endian, like Intel C3D
  return v;
}

TEST(C3dRealFiles, QualisysMatchesTheIndependentReader) {
  const C3dFile f = ReadOrDie("Qualisys.c3d");
  EXPECT_EQ(f.processor, C3dProcessor::kIntel);
  ASSERT_EQ(f.num_points(), 55);
  EXPECT_EQ(f.point_labels[0], "L_IAS");
  EXPECT_EQ(f.point_labels[15], "L_FLE");
  EXPECT_EQ(f.point_labels[20], "L_FAL");
  EXPECT_EQ(f.point_labels[35], "R_FM1");
  EXPECT_EQ(f.first_frame, 705);
  EXPECT_EQ(f.num_frames, 340);  // 705..1044
  EXPECT_DOUBLE_EQ(f.point_rate, 200);
  EXPECT_LT(f.point_scale, 0);  // float storage
  EXPECT_EQ(f.point_units, "mm");
  EXPECT_EQ(f.analog_values_per_frame, 69 * 10);
  EXPECT_EQ(CountMissing(f), 0);
  const std::pair<const char*, double> expected[] = {{"LHS", 3.590}, {"RTO", 3.685}, {"RHS", 4.050}, {"LTO", 4.160},
                                                     {"LHS", 4.535}, {"RTO", 4.650}, {"RHS", 5.030}};
  ASSERT_EQ(f.events.size(), 7u);
  for (int i = 0; i < 7; ++i) {
    EXPECT_EQ(f.events[i].label, expected[i].first) << i;
    EXPECT_NEAR(f.events[i].time_s, expected[i].second, 5e-4) << i;
  }
  ASSERT_NE(f.FindParameter("manufacturer", "company"), nullptr);
  EXPECT_EQ(f.FindParameter("MANUFACTURER", "COMPANY")->strings.at(0), "Qualisys");
}

TEST(C3dRealFiles, QualisysCoordinatesEqualAHandDecode) {
  const C3dFile f = ReadOrDie("Qualisys.c3d");
  auto bytes = ReadFile(C3dPath("Qualisys.c3d"));
  ASSERT_TRUE(bytes.ok());
  const size_t data_start = (Le16(*bytes, 16) - 1) * 512;  // header word 9
  const size_t frame_bytes = (4 * 55 + 690) * 4;          // X Y Z residual per point, then analog
  for (int64_t t : {0, 1, 170, 339}) {
    for (int j : {0, 15, 54}) {
      for (int a = 0; a < 3; ++a) {
        EXPECT_EQ(f.at(t, j, a), LeFloat(*bytes, data_start + t * frame_bytes + j * 16 + a * 4))
            << "frame " << t << " point " << j << " axis " << a;
      }
    }
  }
  // And in millimetres of a lab: the left anterior iliac spine at hip height.
  EXPECT_NEAR(f.at(0, 0, 0), -220.123, 1e-3);
  EXPECT_NEAR(f.at(0, 0, 1), 306.425, 1e-3);
  EXPECT_NEAR(f.at(0, 0, 2), 846.336, 1e-3);
}

TEST(C3dRealFiles, ViconMatchesTheIndependentReader) {
  const C3dFile f = ReadOrDie("Vicon.c3d");
  EXPECT_EQ(f.processor, C3dProcessor::kIntel);
  ASSERT_EQ(f.num_points(), 51);
  EXPECT_EQ(f.point_labels[0], "boite:gauche_ext");
  EXPECT_EQ(f.point_labels[8], "Daphnee:ASISr");
  EXPECT_EQ(f.first_frame, 1);
  EXPECT_EQ(f.num_frames, 580);
  EXPECT_DOUBLE_EQ(f.point_rate, 100);
  EXPECT_LT(f.point_scale, 0);
  EXPECT_EQ(f.analog_values_per_frame, 38 * 20);
  EXPECT_TRUE(f.events.empty());
  EXPECT_EQ(CountMissing(f), 305);
}

TEST(C3dRealFiles, TruncatedOptotrakIsAnErrorNamingBothCounts) {
  auto f = ReadC3dFile(C3dPath("Optotrak.c3d"));
  ASSERT_FALSE(f.ok());
  EXPECT_EQ(f.status().code(), absl::StatusCode::kInvalidArgument);
  const std::string m(f.status().message());
  EXPECT_NE(m.find("Optotrak.c3d"), std::string::npos) << m;
  EXPECT_NE(m.find("1149 frames"), std::string::npos) << m;
  EXPECT_NE(m.find("holds 29"), std::string::npos) << m;
}

TEST(C3dRealFiles, TruncatedOptotrakReadsWhatIsThereWhenAsked) {
  const C3dFile f = ReadOrDie("Optotrak.c3d", {.allow_truncated = true});
  EXPECT_EQ(f.processor, C3dProcessor::kIntel);
  EXPECT_LT(f.point_scale, 0);  // float storage
  EXPECT_EQ(f.first_frame, 1);
  EXPECT_EQ(f.num_points(), 54);
  EXPECT_EQ(f.num_frames, 29);
  EXPECT_DOUBLE_EQ(f.point_rate, 30);
  EXPECT_EQ(f.analog_values_per_frame, 0);
  ASSERT_EQ(f.warnings.size(), 1u);
  EXPECT_NE(f.warnings[0].find("29 of the 1149"), std::string::npos) << f.warnings[0];
}

void ExpectSamePoints(const C3dFile& a, const C3dFile& b, float tolerance) {
  ASSERT_EQ(a.num_frames, b.num_frames);
  ASSERT_EQ(a.point_labels, b.point_labels);
  ASSERT_EQ(a.points.size(), b.points.size());
  for (size_t i = 0; i < a.points.size(); ++i) {
    if (std::isnan(a.points[i])) {
      ASSERT_TRUE(std::isnan(b.points[i])) << i;
    } else {
      ASSERT_NEAR(a.points[i], b.points[i], tolerance) << i;
    }
  }
}

TEST(C3dRoundTrip, DecAndBigEndianCopiesReadBackTheSameCoordinates) {
  const C3dFile original = ReadOrDie("Vicon.c3d");  // has missing samples too
  for (C3dProcessor processor : {C3dProcessor::kDec, C3dProcessor::kMips, C3dProcessor::kIntel}) {
    const std::string bytes = WriteC3d(original, processor);
    auto copy = ParseC3d(bytes, "copy.c3d");
    ASSERT_TRUE(copy.ok()) << copy.status();
    EXPECT_EQ(copy->processor, processor);
    EXPECT_EQ(copy->first_frame, original.first_frame);
    EXPECT_DOUBLE_EQ(copy->point_rate, original.point_rate);
    ExpectSamePoints(original, *copy, 0.0f);  // float storage: bit for bit
  }
}

TEST(C3dRoundTrip, EventsSurviveACopy) {
  const C3dFile original = ReadOrDie("Qualisys.c3d");
  auto copy = ParseC3d(WriteC3d(original, C3dProcessor::kMips), "copy.c3d");
  ASSERT_TRUE(copy.ok()) << copy.status();
  ASSERT_EQ(copy->events.size(), original.events.size());
  for (size_t i = 0; i < original.events.size(); ++i) {
    EXPECT_EQ(copy->events[i].label, original.events[i].label);
    EXPECT_NEAR(copy->events[i].time_s, original.events[i].time_s, 1e-5);
  }
  EXPECT_EQ(copy->first_frame, 705);
}

TEST(C3dRoundTrip, ProcessorByteOrdersAreThoseOfTheFormat) {
  C3dFile one;
  one.point_labels = {"A"};
  one.point_rate = 100;
  one.num_frames = 1;
  one.points = {1.0f, 2.0f, -0.5f};
  // The data block follows the header and the parameter blocks; 1.0 is the first value.
  auto first_value = [](const std::string& b, C3dProcessor processor) {
    const size_t block = processor == C3dProcessor::kMips ? (uint8_t(b[16]) << 8 | uint8_t(b[17])) : Le16(b, 16);
    return b.substr((block - 1) * 512, 4);
  };
  EXPECT_EQ(first_value(WriteC3d(one, C3dProcessor::kIntel), C3dProcessor::kIntel), std::string("\x00\x00\x80\x3f", 4));
  EXPECT_EQ(first_value(WriteC3d(one, C3dProcessor::kMips), C3dProcessor::kMips), std::string("\x3f\x80\x00\x00", 4));
  // VAX F_floating 1.0: exponent 129, word order high-low, each word little-endian.
  EXPECT_EQ(first_value(WriteC3d(one, C3dProcessor::kDec), C3dProcessor::kDec), std::string("\x80\x40\x00\x00", 4));
}

TEST(C3dRoundTrip, IntegerStorageScalesByPointScale) {
  C3dFile f = ReadOrDie("Qualisys.c3d");
  f.point_scale = 0.2;  // 0.2 mm steps: the lab's coordinates (within ±6.5 m) fit in 16 bits
  for (C3dProcessor processor : {C3dProcessor::kIntel, C3dProcessor::kDec, C3dProcessor::kMips}) {
    auto copy = ParseC3d(WriteC3d(f, processor), "int.c3d");
    ASSERT_TRUE(copy.ok()) << copy.status();
    EXPECT_NEAR(copy->point_scale, 0.2, 1e-7);
    ExpectSamePoints(f, *copy, 0.1f + 1e-3f);
  }
}

// --- gap filling -----------------------------------------------------------

C3dFile Ramp(int frames, double rate) {
  C3dFile f;
  f.point_labels = {"A", "B"};
  f.point_rate = rate;
  f.num_frames = frames;
  for (int t = 0; t < frames; ++t) {
    for (int j = 0; j < 2; ++j) {
      for (int a = 0; a < 3; ++a) f.points.push_back(float(t * (a + 1) + 100 * j));
    }
  }
  return f;
}

void Drop(C3dFile* f, int point, int from, int count) {
  for (int t = from; t < from + count; ++t) {
    for (int a = 0; a < 3; ++a) f->points[(t * 2 + point) * 3 + a] = std::nanf("");
  }
}

TEST(C3dToMotion, ShortGapsAreInterpolatedLinearly) {
  C3dFile f = Ramp(100, 100);
  Drop(&f, 0, 40, 10);  // 0.1 s: at the limit
  Drop(&f, 1, 0, 3);    // at the start: held from the first present sample
  auto motion = C3dToMotion(f, "gap.c3d");
  ASSERT_TRUE(motion.ok()) << motion.status();
  ASSERT_EQ(motion->joint_names, (std::vector<std::string>{"A", "B"}));
  for (int t = 40; t < 50; ++t) EXPECT_FLOAT_EQ(motion->at(t, 0, 2), 3.0f * t) << t;  // the ramp itself
  for (int t = 0; t < 3; ++t) EXPECT_FLOAT_EQ(motion->at(t, 1, 0), 103.0f) << t;
  EXPECT_TRUE(motion->unusable_joints.empty());
}

TEST(C3dToMotion, LongGapIsBridgedAndListedNotRefused) {
  C3dFile f = Ramp(100, 100);
  f.first_frame = 11;
  Drop(&f, 1, 20, 11);
  Drop(&f, 0, 90, 10);  // a short one at the end: held, not listed
  auto motion = C3dToMotion(f, "gap.c3d");
  ASSERT_TRUE(motion.ok()) << motion.status();
  EXPECT_EQ(motion->joint_names, (std::vector<std::string>{"A", "B"}));
  EXPECT_TRUE(motion->unusable_joints.empty());
  EXPECT_EQ(motion->gaps, (std::vector<MotionGap>{{.joint = 1, .start = 20, .frames = 11}}));
  for (int t = 20; t < 31; ++t) EXPECT_FLOAT_EQ(motion->at(t, 1, 0), 100.0f + t) << t;  // bridged along the ramp
  for (int t = 90; t < 100; ++t) EXPECT_FLOAT_EQ(motion->at(t, 0, 0), 89.0f) << t;
  // A longer limit counts it as short.
  auto lenient = C3dToMotion(f, "gap.c3d", {.max_gap_seconds = 0.2});
  ASSERT_TRUE(lenient.ok());
  EXPECT_TRUE(lenient->gaps.empty());
  // A marker with no sample at all is left out, and says so.
  Drop(&f, 1, 0, 100);
  auto never = C3dToMotion(f, "gap.c3d");
  ASSERT_TRUE(never.ok());
  EXPECT_EQ(never->joint_names, std::vector<std::string>{"A"});
  EXPECT_EQ(never->unusable_joints, std::vector<std::string>{"B: missing in every frame"});
}

// --- the gait trials --------------------------------------------------------

std::string GaitPath(const std::string& name) { return std::string(DTFCN_TEST_GAIT_DIR) + "/" + name; }

TEST(C3dGaitTrials, EventsEqualTheIndependentReader) {
  const auto expected = testing::ReadEventsCsv(GaitPath("EVENTS.csv"));
  ASSERT_EQ(expected.size(), 10u);
  int events = 0;
  for (const auto& [name, csv] : expected) {
    auto file = ReadC3dFile(GaitPath(name));
    ASSERT_TRUE(file.ok()) << file.status();
    EXPECT_DOUBLE_EQ(file->point_rate, csv[0].rate) << name;
    EXPECT_EQ(file->first_frame, csv[0].first_frame) << name;
    EXPECT_EQ(file->first_frame + file->num_frames - 1, csv[0].last_frame) << name;
    // The CSV lists foot events by time; the file may hold General ones beside them.
    std::vector<const C3dEvent*> feet;
    for (const C3dEvent& e : file->events) {
      if (e.context == "Left" || e.context == "Right") feet.push_back(&e);
    }
    std::stable_sort(feet.begin(), feet.end(), [](const C3dEvent* a, const C3dEvent* b) { return a->time_s < b->time_s; });
    ASSERT_EQ(feet.size(), csv.size()) << name;
    for (size_t i = 0; i < csv.size(); ++i) {
      const C3dEvent& e = *feet[i];
      EXPECT_EQ(e.context, csv[i].context) << name << " event " << i;
      EXPECT_EQ(e.label, csv[i].label) << name << " event " << i;
      EXPECT_NEAR(e.time_s, csv[i].time_s, 5e-5) << name << " event " << i;
      const int64_t index = std::llround(e.time_s * file->point_rate) + 1 - file->first_frame;
      EXPECT_EQ(index, csv[i].index) << name << " event " << i;
      EXPECT_EQ(index >= 0 && index < file->num_frames, csv[i].in_range) << name << " event " << i;
      if (file->FindParameter("EVENT", "ICON_IDS") != nullptr) {
        EXPECT_EQ(e.icon_id, e.label == "Foot Strike" ? 1 : 2) << name << " event " << i;  // Nexus' icons
      }
      ++events;
    }
  }
  EXPECT_EQ(events, 133);  // every row of EVENTS.csv
}

TEST(C3dGaitTrials, ModelOutputsAreNoMarkers) {
  auto file = ReadC3dFile(GaitPath("btkdata/PiG__PiG_Motion-FlatFoot-Full.c3d"));
  ASSERT_TRUE(file.ok()) << file.status();
  std::map<std::string, int> outputs;
  for (int j = 0; j < file->num_points(); ++j) {
    if (!file->is_marker(j)) ++outputs[file->point_outputs[j]];
  }
  EXPECT_EQ(outputs, (std::map<std::string, int>{{"ANGLES", 26}, {"FORCES", 20}, {"MOMENTS", 18}, {"POWERS", 16}}));
  auto motion = C3dToMotion(*file, "Full.c3d");
  ASSERT_TRUE(motion.ok()) << motion.status();
  EXPECT_EQ(motion->num_joints(), file->num_points() - 80);
  EXPECT_LT(motion->FindJoint("LHipAngles"), 0);
  EXPECT_GE(motion->FindJoint("LKNE"), 0);
  // Virtual markers a model placed (POINT:MODELED_MARKERS) are positions: markers.
  auto treadmill = ReadC3dFile(GaitPath("gaitalytics/treadmill_events.c3d"));
  ASSERT_TRUE(treadmill.ok()) << treadmill.status();
  const auto lasi = std::find(treadmill->point_labels.begin(), treadmill->point_labels.end(), "LASI");
  ASSERT_NE(lasi, treadmill->point_labels.end());
  EXPECT_TRUE(treadmill->is_marker(static_cast<int>(lasi - treadmill->point_labels.begin())));
}

// A written file's EVENT:TIMES rewritten in another layout real files use.
std::string WithTimesLayout(std::string bytes, const std::vector<C3dEvent>& events, bool n_by_2) {
  const size_t name = bytes.find("TIMES");
  EXPECT_NE(name, std::string::npos);
  const size_t type = name + 5 + 2;  // after the name and the offset to the next record
  const int n = static_cast<int>(events.size());
  std::string values;
  auto put = [&](float v) { values.append(reinterpret_cast<const char*>(&v), 4); };
  std::string dims;
  if (n_by_2) {  // N x 2: every event's minutes, then every event's seconds
    dims = {2, static_cast<char>(n), 2};
    for (const C3dEvent& e : events) put(std::floor(e.time_s / 60));
    for (const C3dEvent& e : events) put(static_cast<float>(e.time_s - 60 * std::floor(e.time_s / 60)));
  } else {  // one dimension of seconds
    dims = {1, static_cast<char>(n)};
    for (const C3dEvent& e : events) put(static_cast<float>(e.time_s));
  }
  // Written over the 2 x N record's dimensions and values (as long, or
  // shorter: the offset to the next record stays, so the rest is skipped).
  const std::string replacement = dims + values;
  EXPECT_LE(replacement.size(), size_t{1 + 2 + 8} * n);
  bytes.replace(type + 1, replacement.size(), replacement);
  return bytes;
}

TEST(C3dRoundTrip, EveryEventTimesLayoutReadsTheSameEvents) {
  C3dFile f;
  f.point_labels = {"P"};
  f.point_rate = 100;
  f.num_frames = 5;
  f.points.assign(15, 1.0f);
  f.events = {{"Left", "Foot Strike", 61.25}, {"Right", "Foot Off", 1.5}, {"General", "Event", 2.0}};
  const std::string two_by_n = WriteC3d(f);
  for (const bool n_by_2 : {true, false}) {
    auto read = ParseC3d(WithTimesLayout(two_by_n, f.events, n_by_2), n_by_2 ? "nx2.c3d" : "seconds.c3d");
    ASSERT_TRUE(read.ok()) << read.status();
    ASSERT_EQ(read->events.size(), 3u) << n_by_2;
    for (int i = 0; i < 3; ++i) {
      EXPECT_EQ(read->events[i].label, f.events[i].label);
      EXPECT_EQ(read->events[i].context, f.events[i].context);
      EXPECT_NEAR(read->events[i].time_s, f.events[i].time_s, 1e-5) << n_by_2 << " " << i;
    }
  }
}

TEST(C3dToMotion, ViconGapsEitherFilledOrReported) {
  const C3dFile f = ReadOrDie("Vicon.c3d");
  auto motion = C3dToMotion(f, "Vicon.c3d");
  ASSERT_TRUE(motion.ok()) << motion.status();
  EXPECT_EQ(motion->num_joints() + static_cast<int>(motion->unusable_joints.size()), 51);
  EXPECT_EQ(motion->num_frames, 580);
  for (float v : motion->positions) ASSERT_TRUE(std::isfinite(v));
}

// --- malformed input -------------------------------------------------------

// A small valid file to break: 3 points, 10 frames, one event.
std::string SmallFile() {
  C3dFile f;
  f.point_labels = {"P1", "P2", "P3"};
  f.point_rate = 50;
  f.num_frames = 10;
  f.points.assign(10 * 3 * 3, 1.5f);
  f.events.push_back({"Left", "Foot Strike", 0.1});
  return WriteC3d(f);
}

// Offset of a parameter record's name in the parameter section.
size_t NameAt(const std::string& bytes, const std::string& name) {
  const size_t at = bytes.find(name, 512);
  EXPECT_NE(at, std::string::npos) << name;
  return at;
}
// Offset of the first value of parameter `name` (scalar or one-dimensional char).
size_t ValueAt(const std::string& bytes, const std::string& name) {
  const size_t after_name = NameAt(bytes, name) + name.size();
  const int dims = static_cast<int8_t>(bytes[after_name + 3]);
  return after_name + 4 + dims;
}
void PutFloat(std::string* b, size_t at, float v) { std::memcpy(b->data() + at, &v, 4); }
void PutInt16(std::string* b, size_t at, int v) {
  (*b)[at] = char(v & 0xff);
  (*b)[at + 1] = char((v >> 8) & 0xff);
}

struct Malformed {
  const char* what;
  void (*corrupt)(std::string*);
  absl::StatusCode code;
  const char* message;  // part of the error
};

const Malformed kMalformed[] = {
    {"shorter than a header", [](std::string* b) { b->resize(300); }, absl::StatusCode::kInvalidArgument,
     "shorter than the 512-byte header"},
    {"wrong key", [](std::string* b) { (*b)[1] = 0x51; }, absl::StatusCode::kInvalidArgument, "not a C3D file"},
    {"parameter block inside the header", [](std::string* b) { (*b)[0] = 1; }, absl::StatusCode::kInvalidArgument,
     "lies inside the header"},
    {"parameter block past the end", [](std::string* b) { (*b)[0] = char(200); },
     absl::StatusCode::kInvalidArgument, "starts past the end"},
    {"unknown processor", [](std::string* b) { (*b)[512 + 3] = 83; }, absl::StatusCode::kInvalidArgument,
     "processor type 83"},
    {"parameter offset loops back", [](std::string* b) { PutInt16(b, NameAt(*b, "USED") + 4, -6); },
     absl::StatusCode::kInvalidArgument, "offset to the next parameter record"},
    {"parameter offset past the section", [](std::string* b) { PutInt16(b, NameAt(*b, "USED") + 4, 30000); },
     absl::StatusCode::kInvalidArgument, "offset to the next parameter record"},
    {"negative dimensions", [](std::string* b) { (*b)[NameAt(*b, "RATE") + 4 + 3] = char(-2); },
     absl::StatusCode::kInvalidArgument, "-2 dimensions"},
    {"unknown data type", [](std::string* b) { (*b)[NameAt(*b, "RATE") + 4 + 2] = 3; },
     absl::StatusCode::kInvalidArgument, "data type 3"},
    {"more values than the section holds",
     [](std::string* b) {
       const size_t at = NameAt(*b, "LABELS") + 6 + 4;  // dims of the 2-D label array
       (*b)[at] = char(255);
       (*b)[at + 1] = char(255);
     },
     absl::StatusCode::kInvalidArgument, "more than the"},
    {"NaN scale", [](std::string* b) { PutFloat(b, ValueAt(*b, "SCALE"), std::nanf("")); },
     absl::StatusCode::kInvalidArgument, "POINT:SCALE is nan"},
    {"zero rate", [](std::string* b) { PutFloat(b, ValueAt(*b, "RATE"), 0.0f); }, absl::StatusCode::kInvalidArgument,
     "POINT:RATE is 0"},
    {"labels shorter than points", [](std::string* b) { PutInt16(b, 2, 4); }, absl::StatusCode::kInvalidArgument,
     "names 3 points, fewer than the 4 stored"},
    {"empty frame range",
     [](std::string* b) {
       PutInt16(b, 6, 20);
       PutInt16(b, 8, 10);
       PutInt16(b, ValueAt(*b, "ACTUAL_START_FIELD"), 20);
       PutInt16(b, ValueAt(*b, "ACTUAL_END_FIELD"), 10);
     },
     absl::StatusCode::kInvalidArgument, "frame range 20..10"},
    {"data section inside the parameters", [](std::string* b) { PutInt16(b, 16, 2); },
     absl::StatusCode::kInvalidArgument, "does not lie after the parameter section"},
    {"truncated data", [](std::string* b) { b->resize(b->size() - 100); }, absl::StatusCode::kInvalidArgument,
     "promises 10 frames"},
    {"parameter of an undefined group", [](std::string* b) { (*b)[NameAt(*b, "RATE") - 1] = 9; },
     absl::StatusCode::kInvalidArgument, "group 9, which the file does not define"},
    {"event times 3 x N: no layout a file uses", [](std::string* b) { (*b)[NameAt(*b, "TIMES") + 5 + 4] = 3; },
     absl::StatusCode::kInvalidArgument, "EVENT:TIMES has dimensions [3, 1] and 3 values for 1 events: neither"},
    {"frames over the limit, before allocating",
     [](std::string* b) {
       PutInt16(b, 8, 65534);
       PutInt16(b, ValueAt(*b, "ACTUAL_END_FIELD"), 65534);
     },
     absl::StatusCode::kResourceExhausted, "65534 frames, over the limit of 1000"},
    {"points over the limit", [](std::string* b) { PutInt16(b, 2, 2000); }, absl::StatusCode::kResourceExhausted,
     "2000 points, over the limit of 1024"},
    {"parameter name past the section",
     [](std::string* b) {
       (*b)[512 + 2] = 1;  // one parameter block
       (*b)[512 + 510] = 20;
       (*b)[512 + 511] = 1;
       // Everything before it skipped: point USED's record jumps to the block's end.
       PutInt16(b, NameAt(*b, "USED") + 4, 512 + 510 - static_cast<int>(NameAt(*b, "USED") + 4));
     },
     absl::StatusCode::kInvalidArgument, "runs past the end of the parameter section"},
};

TEST(C3dMalformed, EveryCaseIsAClearErrorNamingTheSource) {
  ASSERT_TRUE(ParseC3d(SmallFile(), "small.c3d").ok());
  const C3dReadOptions options{.max_points = 1024, .max_frames = 1000};
  for (const Malformed& m : kMalformed) {
    std::string bytes = SmallFile();
    m.corrupt(&bytes);
    auto f = ParseC3d(bytes, "small.c3d", options);
    ASSERT_FALSE(f.ok()) << m.what;
    EXPECT_EQ(f.status().code(), m.code) << m.what << ": " << f.status();
    const std::string message(f.status().message());
    EXPECT_NE(message.find("small.c3d"), std::string::npos) << m.what << ": " << message;
    EXPECT_NE(message.find(m.message), std::string::npos) << m.what << ": " << message;
  }
  EXPECT_GE(std::size(kMalformed), 15u);
}

// Found by c3d_fuzzer: POINT:USED of -55 (a negative count) was cast to
// uint16 from a double, undefined behaviour. Now a warning; the header decides.
TEST(C3dMalformed, NegativeCountsAreWarningsNotCasts) {
  std::string bytes = SmallFile();
  PutInt16(&bytes, ValueAt(bytes, "USED"), -55);
  auto f = ParseC3d(bytes, "small.c3d");
  ASSERT_TRUE(f.ok()) << f.status();
  EXPECT_EQ(f->num_points(), 3);
  ASSERT_EQ(f->warnings.size(), 1u);
  EXPECT_NE(f->warnings[0].find("POINT:USED says -55 points, the header 3"), std::string::npos) << f->warnings[0];
}

TEST(C3dMalformed, EveryPrefixOfARealFileIsRefusedCleanly) {
  auto bytes = ReadFile(C3dPath("Optotrak.c3d"));
  ASSERT_TRUE(bytes.ok());
  for (size_t n = 0; n < 20000; n += 97) {
    auto f = ParseC3d(absl::string_view(*bytes).substr(0, n), "prefix.c3d");
    EXPECT_FALSE(f.ok()) << n;
  }
}

// --- gait events as ground truth ---------------------------------------------

TEST(GaitEvents, QualisysHeelStrikesGiveAlternatingSteps) {
  const C3dFile f = ReadOrDie("Qualisys.c3d");
  auto strikes = HeelStrikes(f.events, "Qualisys.c3d");
  ASSERT_TRUE(strikes.ok()) << strikes.status();
  ASSERT_EQ(strikes->size(), 4u);  // LHS 3.590, RHS 4.050, LHS 4.535, RHS 5.030; toe-offs are not strikes
  EXPECT_TRUE((*strikes)[0].left);
  EXPECT_FALSE((*strikes)[1].left);
  EXPECT_NEAR((*strikes)[3].time_s, 5.030, 5e-4);
  auto labels = GaitStepLabels(f, "Qualisys.c3d", /*left_step=*/1, /*right_step=*/2);
  ASSERT_TRUE(labels.ok()) << labels.status();
  ASSERT_EQ(labels->size(), 340u);
  // Frame t is at (704 + t) / 200 s: the strikes fall on frames 14, 106, 203 and 302.
  std::vector<std::pair<int64_t, int>> changes = {{0, (*labels)[0]}};
  for (size_t t = 1; t < labels->size(); ++t) {
    if ((*labels)[t] != (*labels)[t - 1]) changes.emplace_back(t, (*labels)[t]);
  }
  EXPECT_EQ(changes, (std::vector<std::pair<int64_t, int>>{{0, 1}, {14, 2}, {106, 1}, {203, 2}, {302, 1}}));
}

TEST(GaitEvents, NexusStyleContextsAndErrors) {
  const std::vector<C3dEvent> nexus = {{"Right", "Foot Strike", 1.0}, {"Left", "Foot Off", 1.1},
                                       {"Left", "Foot Strike", 1.5}, {"General", "Event", 1.6}};
  auto strikes = HeelStrikes(nexus, "take.c3d");
  ASSERT_TRUE(strikes.ok()) << strikes.status();
  ASSERT_EQ(strikes->size(), 2u);
  EXPECT_FALSE((*strikes)[0].left);
  EXPECT_TRUE((*strikes)[1].left);
  auto twice = HeelStrikes({{"", "LHS", 1.0}, {"", "LHS", 1.5}}, "take.c3d");
  ASSERT_FALSE(twice.ok());
  EXPECT_NE(twice.status().message().find("take.c3d: heel strikes at 1.000 s and 1.500 s are both left"),
            std::string::npos)
      << twice.status();
  auto none = HeelStrikes({{"Left", "Foot Off", 1.0}}, "take.c3d");
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.status().message().find("no heel-strike events"), std::string::npos) << none.status();
}

TEST(GaitEvents, DatasetSequenceLabelledByItsEvents) {
  const std::filesystem::path dir = std::filesystem::path(::testing::TempDir()) / "gait_dataset";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  std::filesystem::create_symlink(C3dPath("Qualisys.c3d"), dir / "walk.c3d");
  const std::string manifest = R"({"name": "gait", "frame_rate": 200,
      "label_names": ["standing", "left_step", "right_step"],
      "sequences": [{"motion": "walk.c3d", "labels_from_events": "gait_steps"}]})";
  ASSERT_TRUE(WriteFileAtomically((dir / "manifest.json").string(), manifest).ok());
  auto dataset = LoadDataset(dir.string());
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  ASSERT_EQ(dataset->sequences.size(), 1u);
  EXPECT_EQ(dataset->sequences[0].motion.num_frames, 340);
  EXPECT_EQ(dataset->sequences[0].labels[0], 1);
  EXPECT_EQ(dataset->sequences[0].labels[14], 2);
  // A rule the reader does not know, or a label file beside it, is refused.
  std::string unknown = manifest;
  unknown.replace(unknown.find("gait_steps"), 10, "gait_phase");
  auto refused = ParseManifest(unknown, "m.json");
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("labels_from_events is 'gait_phase'"), std::string::npos) << refused.status();
}

}  // namespace
}  // namespace dtfcn

// The JSON rules of `dtfcn --format json` (client/cli/proto_json.h) and the
// schema derived from them.
#include "client/cli/proto_json.h"

#include <cmath>
#include <limits>

#include "dtfcn/v1/model.pb.h"
#include "dtfcn/v1/records.pb.h"
#include "dtfcn/v1/segmenter.pb.h"
#include "dtfcn/v1/trainer.pb.h"
#include "google/protobuf/struct.pb.h"
#include "google/protobuf/util/json_util.h"
#include "google/protobuf/util/message_differencer.h"
#include "gtest/gtest.h"

namespace dtfcn::cli {
namespace {

TEST(ProtoJsonTest, EveryFieldIsPrintedZerosIncludedAndUnsetMessagesAreNull) {
  EXPECT_EQ(ToJson(v1::TakeSegment()),
            R"({"label":"","start_frame":0,"end_frame":0,"start_s":0,"end_s":0,"confidence":0})");
  v1::TakeRecord record;
  record.set_num_frames(2752);
  EXPECT_EQ(ToJson(record),
            R"({"file":"","file_size":0,"sha256":"","format":"","frame_rate":0,"num_frames":2752,"duration_s":0,)"
            R"("model":"","version":0,"skeleton_map":"","segments":[],"probabilities":null,"unknown_fraction":null,)"
            R"("absent_points":[]})");
}

TEST(ProtoJsonTest, IntegersAreNumbersAndFloatsTheShortestDecimalThatReadsBack) {
  v1::TakeSegment s;
  s.set_end_frame(int64_t{1} << 52);
  s.set_start_s(1.0 / 3.0);
  s.set_end_s(120);
  s.set_confidence(0.93f);
  EXPECT_EQ(ToJson(s), R"({"label":"","start_frame":0,"end_frame":4503599627370496,"start_s":0.3333333333333333,)"
                       R"("end_s":120,"confidence":0.93})");
  s.set_start_s(std::numeric_limits<double>::quiet_NaN());
  s.set_end_s(-std::numeric_limits<double>::infinity());
  s.set_confidence(std::numeric_limits<float>::infinity());
  EXPECT_EQ(ToJson(s), R"({"label":"","start_frame":0,"end_frame":4503599627370496,"start_s":null,"end_s":null,)"
                       R"("confidence":null})");
}

TEST(ProtoJsonTest, StringsAreEscapedAndInvalidUtf8Replaced) {
  v1::TakeSegment s;
  s.set_label("a\"b\\c\nd\te\x01 \xc3\xa9 \xe2\x82\xac");  // quote, backslash, controls, é, €
  EXPECT_NE(ToJson(s).find(R"("label":"a\"b\\c\nd\te\u0001 é €")"), std::string::npos) << ToJson(s);
  v1::TakeRecord r;
  r.set_file(std::string("take\xff\xc3.bvh"));  // a file name in another encoding; \xc3 without its continuation
  EXPECT_NE(ToJson(r).find(R"("file":"take\ufffd\ufffd.bvh")"), std::string::npos) << ToJson(r);
}

TEST(ProtoJsonTest, EnumsByNameOptionalFieldsNullWhenUnsetOneofsOnlyTheMemberSet) {
  v1::Job job;
  job.set_state(v1::Job::RUNNING);
  EXPECT_NE(ToJson(job).find(R"("state":"RUNNING")"), std::string::npos);
  v1::ArchitectureConfig a;
  EXPECT_NE(ToJson(a).find(R"("max_lookahead_frames":null)"), std::string::npos) << ToJson(a);
  a.set_max_lookahead_frames(0);
  EXPECT_NE(ToJson(a).find(R"("max_lookahead_frames":0)"), std::string::npos) << ToJson(a);
  v1::StreamSegmentResponse response;
  response.mutable_ready()->set_model("walker");
  const std::string json = ToJson(response);
  EXPECT_EQ(json.rfind(R"({"ready":{"model":"walker",)", 0), 0u) << json;
  EXPECT_EQ(json.find("\"labels\""), std::string::npos) << json;
}

TEST(ProtoJsonTest, MapsAreObjectsWithSortedKeys) {
  v1::ModelCard card;
  (*card.mutable_library_versions())["libtorch"] = "1.13.0";
  (*card.mutable_library_versions())["dtfcn"] = "0.1.0";
  EXPECT_NE(ToJson(card).find(R"("library_versions":{"dtfcn":"0.1.0","libtorch":"1.13.0"})"), std::string::npos);
}

TEST(ProtoJsonTest, ProtobufsOwnJsonParserReadsTheOutputBack) {
  v1::Job job;
  job.set_id("job-1");
  job.set_state(v1::Job::SUCCEEDED);
  job.set_published_version(3);
  job.mutable_spec()->mutable_architecture()->set_max_lookahead_seconds(0.25);
  job.mutable_progress()->set_train_loss(0.125);
  auto* fold = job.mutable_cross_validation()->add_folds();
  fold->mutable_test()->set_frame_accuracy(97.5);
  fold->add_test_sequences(4);
  v1::Job back;
  ASSERT_TRUE(google::protobuf::util::JsonStringToMessage(ToJson(job), &back).ok()) << ToJson(job);
  EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equals(job, back)) << back.DebugString();
}

// The schema as a google.protobuf.Struct (protobuf's JSON parser reads any JSON).
google::protobuf::Struct ParsedSchema() {
  const std::string schema = JsonSchemaOf("t", "d", {{"take", v1::TakeRecord::descriptor(), "a take"}});
  google::protobuf::Struct parsed;
  EXPECT_TRUE(google::protobuf::util::JsonStringToMessage(schema, &parsed).ok()) << schema;
  return parsed;
}

TEST(ProtoJsonTest, SchemaRequiresEveryFieldAllowsNoOtherAndNullOnlyWhereThePrinterWritesIt) {
  const google::protobuf::Struct schema = ParsedSchema();
  const auto& defs = schema.fields().at("$defs").struct_value().fields();
  ASSERT_TRUE(defs.contains("take") && defs.contains("dtfcn.v1.TakeRecord") && defs.contains("dtfcn.v1.TakeSegment") &&
              defs.contains("dtfcn.v1.FrameProbabilities"));
  const auto& take = defs.at("dtfcn.v1.TakeRecord").struct_value().fields();
  EXPECT_FALSE(take.at("additionalProperties").bool_value());
  const auto& required = take.at("required").list_value().values();
  ASSERT_EQ(required.size(), static_cast<size_t>(v1::TakeRecord::descriptor()->field_count()));
  for (int i = 0; i < v1::TakeRecord::descriptor()->field_count(); ++i) {
    EXPECT_EQ(required[i].string_value(), v1::TakeRecord::descriptor()->field(i)->name());
  }
  const auto& properties = take.at("properties").struct_value().fields();
  EXPECT_EQ(properties.at("num_frames").struct_value().fields().at("type").string_value(), "integer");
  EXPECT_EQ(properties.at("file").struct_value().fields().at("type").string_value(), "string");
  const auto& any_of = properties.at("probabilities").struct_value().fields().at("anyOf").list_value().values();
  ASSERT_EQ(any_of.size(), 2u);
  EXPECT_EQ(any_of[0].struct_value().fields().at("$ref").string_value(), "#/$defs/dtfcn.v1.FrameProbabilities");
  EXPECT_EQ(any_of[1].struct_value().fields().at("type").string_value(), "null");
  const auto& segments = properties.at("segments").struct_value().fields();
  EXPECT_EQ(segments.at("type").string_value(), "array");
  EXPECT_EQ(segments.at("items").struct_value().fields().at("$ref").string_value(), "#/$defs/dtfcn.v1.TakeSegment");
}

}  // namespace
}  // namespace dtfcn::cli

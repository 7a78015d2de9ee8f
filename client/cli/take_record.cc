#include "client/cli/take_record.h"

#include "model/io/motion_file.h"
#include "model/io/motion_proto.h"
#include "model/util/file_util.h"
#include "model/util/sha256.h"
#include "model/util/status_macros.h"

namespace dtfcn::cli {

absl::StatusOr<v1::TakeRecord> SegmentTake(const client::SegmenterClient& segmenter, const TakeRequest& take,
                                           const std::string& file) {
  ASSIGN_OR_RETURN(std::string bytes, ReadFile(file));
  ASSIGN_OR_RETURN(const MotionFormat format, MotionFormatOf(file));
  v1::TakeRecord record;
  record.set_file(file);
  record.set_file_size(static_cast<int64_t>(bytes.size()));
  record.set_sha256(Sha256Hex(bytes));
  record.set_format(format == MotionFormat::kBvh ? "bvh" : format == MotionFormat::kC3d ? "c3d" : "amc");

  v1::SegmentRequest request;
  request.set_model(take.model);
  request.set_version(take.version);
  request.set_include_probabilities(take.probabilities);
  request.set_skeleton_map(take.skeleton_map);
  request.set_disable_unknown(take.no_unknown);
  RETURN_IF_ERROR(SetMotionFile(file, std::move(bytes), request.mutable_motion(), take.asf));
  ASSIGN_OR_RETURN(v1::SegmentResponse response, segmenter.Segment(request));  // retried while UNAVAILABLE
  const double rate = response.frame_rate();
  if (!(rate > 0)) return absl::InternalError("the server's answer has no frame rate (is it older than this client?)");
  auto seconds = [rate](int64_t frame) { return static_cast<double>(frame) / rate; };
  record.set_frame_rate(rate);
  record.set_num_frames(response.num_frames());
  record.set_duration_s(seconds(response.num_frames()));
  record.set_model(response.model());
  record.set_version(response.version());
  record.set_skeleton_map(response.skeleton_map());
  *record.mutable_absent_points() = response.absent_points();
  for (const v1::Segment& s : response.segments()) {
    v1::TakeSegment* segment = record.add_segments();
    segment->set_label(s.label());
    segment->set_start_frame(s.start_frame());
    segment->set_end_frame(s.end_frame());
    segment->set_start_s(seconds(s.start_frame()));
    segment->set_end_s(seconds(s.end_frame()));
    segment->set_confidence(s.confidence());
  }
  if (response.has_probabilities()) *record.mutable_probabilities() = std::move(*response.mutable_probabilities());
  if (response.frame_unknown_size() > 0) {
    int64_t unknown = 0;
    for (bool u : response.frame_unknown()) unknown += u;
    record.set_unknown_fraction(static_cast<double>(unknown) / static_cast<double>(response.frame_unknown_size()));
  }
  return record;
}

}  // namespace dtfcn::cli

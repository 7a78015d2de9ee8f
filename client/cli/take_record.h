// One motion file through dtfcn-server, as the record `dtfcn segment
// --format json` and `dtfcn ingest` print (v1::TakeRecord).
#ifndef DTFCN_CLIENT_CLI_TAKE_RECORD_H_
#define DTFCN_CLIENT_CLI_TAKE_RECORD_H_

#include <cstdint>
#include <string>

#include "absl/status/statusor.h"
#include "client/lib/client.h"
#include "dtfcn/v1/records.pb.h"

namespace dtfcn::cli {

struct TakeRequest {
  std::string model;    // "" = the server's only model
  int64_t version = 0;  // 0 = the latest
  std::string skeleton_map;
  bool probabilities = false;
  bool no_unknown = false;  // SegmentRequest.disable_unknown
  std::string asf;  // an AMC take's skeleton; empty = the .asf beside it
};

// Reads `file`, has the server segment it, and fills every field of its
// record. Errors are the server's (or the file system's), without the path.
absl::StatusOr<v1::TakeRecord> SegmentTake(const client::SegmenterClient& segmenter, const TakeRequest& request,
                                           const std::string& file);

}  // namespace dtfcn::cli

#endif  // DTFCN_CLIENT_CLI_TAKE_RECORD_H_

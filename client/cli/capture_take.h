// A capture of several performers to replay as one live stream: takes side
// by side (one performer each), or one recording whose joints carry two or
// more subject prefixes ("actor1:LKNE", "actor2:LKNE"; Vicon names markers
// so). `dtfcn stream` sends it frame by frame as a capture system would.
#ifndef DTFCN_CLIENT_CLI_CAPTURE_TAKE_H_
#define DTFCN_CLIENT_CLI_CAPTURE_TAKE_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "dtfcn/v1/segmenter.pb.h"
#include "model/io/motion.h"
#include "model/io/motion_file.h"

namespace dtfcn::cli {

struct PerformerTake {
  std::string name;
  Motion motion;  // this performer's joints only
  // Per frame of the capture: 1 where the performer is absent (after its
  // take ends, or a frame in which every one of its points is lost).
  std::vector<char> absent;
};

struct CaptureTake {
  double frame_rate = 0;
  int64_t num_frames = 0;  // of the longest take
  std::vector<PerformerTake> performers;
};

// One performer per file, named by the file's stem (made unique); a
// shorter take's performer is absent after its end. One file of several
// subject prefixes gives a performer per prefix. INVALID_ARGUMENT naming the
// file for takes of different frame rates.
absl::StatusOr<CaptureTake> ReadCapture(const std::vector<std::string>& files, const MotionReadOptions& read = {});

// The performers' joints split by subject prefix; a single performer (its
// names as they are) when fewer than two prefixes cover every joint.
std::vector<PerformerTake> SplitBySubject(const Motion& motion, const std::string& name);

// Frames [first, first + n) of the capture as a chunk: every present
// performer's positions, in order, and the absent marks when any is absent.
void AppendCaptureFrames(const CaptureTake& take, int64_t first, int64_t n, v1::FrameChunk* chunk);

// The performers, for StreamConfig.performers (model and map left to the caller).
void AddPerformers(const CaptureTake& take, v1::StreamConfig* config);

}  // namespace dtfcn::cli

#endif  // DTFCN_CLIENT_CLI_CAPTURE_TAKE_H_

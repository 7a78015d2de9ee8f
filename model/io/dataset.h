// Labelled datasets on disk: a folder with BVH recordings, one label file per
// recording and a manifest.json (proto dtfcn.v1.DatasetManifest as JSON).
#ifndef DTFCN_MODEL_IO_DATASET_H_
#define DTFCN_MODEL_IO_DATASET_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "dtfcn/v1/model.pb.h"
#include "model/io/bvh.h"
#include "model/io/labels.h"
#include "model/io/motion.h"

namespace dtfcn {

struct LabeledSequence {
  std::string name;         // motion file name without extension
  std::string motion_path;  // absolute or as given
  std::string labels_path;
  Motion motion;
  std::vector<int> labels;  // one class index per frame
};

struct Dataset {
  std::string name;
  std::string root;
  LabelSet labels;
  // The manifest's: the rate a model of this data trains at unless told
  // otherwise. Each sequence keeps its own (motion.frame_rate); training
  // resamples the takes recorded at another rate, as lab trials are.
  double frame_rate = 0.0;
  std::vector<LabeledSequence> sequences;
  // sha256 over the manifest and every listed file (see DatasetFingerprint).
  std::string fingerprint;

  int64_t num_frames() const;
};

inline constexpr char kManifestFileName[] = "manifest.json";

// Loads and validates a dataset folder: every listed file exists and parses,
// every recording's frame rate is positive (it may differ from the
// manifest's: recordings of several labs mix), every label file has
// exactly one label per frame with names from the manifest's label set.
// Errors name the file (and line) that is wrong.
// OK when every sequence has the first one's joint names (in order), which a
// model of the dataset's own joints needs; else INVALID_ARGUMENT naming the
// first that differs. (On the canonical body, takes of any rigs mix.)
absl::Status CheckOneSkeleton(const Dataset& dataset);

absl::StatusOr<Dataset> LoadDataset(const std::string& dir);

// Labels of a C3D's frames from its heel-strike events (model/io/gait.h) as
// indices of `labels`' left_step and right_step.
absl::StatusOr<std::vector<int>> GaitStepLabelsOfFile(const std::string& path, const LabelSet& labels);

// Reads and validates manifest.json only (no recordings).
absl::StatusOr<dtfcn::v1::DatasetManifest> ReadManifest(const std::string& dir);
// The same checks on manifest text; `path` names it in errors.
absl::StatusOr<dtfcn::v1::DatasetManifest> ParseManifest(const std::string& json, const std::string& path);

// sha256 over manifest.json and the listed files in manifest order, each
// hashed as "<relative path>\0<size>\0<contents>" so renames change it too.
absl::StatusOr<std::string> DatasetFingerprint(const std::string& dir,
                                               const dtfcn::v1::DatasetManifest& manifest);

// Writes manifest.json atomically.
absl::Status WriteManifest(const std::string& dir, const dtfcn::v1::DatasetManifest& manifest);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_IO_DATASET_H_

// A dataset arriving through UploadDataset: the header's files are written
// into a hidden staging folder under the data root, each hashed as it
// arrives and fsynced when complete; Commit() checks sizes and sha256, validates the dataset as
// training would load it, and only then renames it to its name. Until then,
// and whenever anything fails, nothing is visible under the name.
#ifndef DTFCN_SERVER_TRAINER_DATASET_UPLOAD_H_
#define DTFCN_SERVER_TRAINER_DATASET_UPLOAD_H_

#include <fstream>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "dtfcn/v1/trainer.pb.h"
#include "model/util/sha256.h"

namespace dtfcn::server {

// Removes the staging folders of uploads a previous run left behind (it
// died mid-upload); returns how many. For the trainer's start.
int RemoveStaleUploads(const std::string& data_root);

class DatasetUpload {
 public:
  // INVALID_ARGUMENT for a bad name, path, size or checksum field, a path
  // listed twice (in any spelling) or a path that is also another's folder;
  // ALREADY_EXISTS if the name is taken; RESOURCE_EXHAUSTED over max_bytes.
  static absl::StatusOr<std::unique_ptr<DatasetUpload>> Start(const std::string& data_root,
                                                              const v1::UploadDatasetRequest::Header& header,
                                                              int64_t max_bytes);
  ~DatasetUpload();  // removes the staging folder unless committed

  // Chunks of one file arrive in order, files in any order but one at a time.
  absl::Status Append(const v1::UploadDatasetRequest::Chunk& chunk);
  // DATA_LOSS naming the file whose size or sha256 differs.
  absl::StatusOr<v1::Dataset> Commit();

 private:
  DatasetUpload() = default;
  absl::Status CloseCurrent();

  std::string data_root_, staging_;
  v1::UploadDatasetRequest::Header header_;
  std::vector<int64_t> received_;
  std::vector<std::string> digests_;  // of closed files
  int current_ = -1;
  std::ofstream out_;
  std::unique_ptr<Sha256> hash_;
  bool committed_ = false;
};

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_TRAINER_DATASET_UPLOAD_H_

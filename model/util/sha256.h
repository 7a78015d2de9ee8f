// SHA-256 (FIPS 180-4), for dataset fingerprints and upload checksums.
#ifndef DTFCN_MODEL_UTIL_SHA256_H_
#define DTFCN_MODEL_UTIL_SHA256_H_

#include <array>
#include <cstdint>
#include <string>
#include "absl/strings/string_view.h"

namespace dtfcn {

class Sha256 {
 public:
  Sha256();
  void Update(absl::string_view data);
  // Finishes the hash; the object must not be updated afterwards.
  std::array<uint8_t, 32> Digest();
  std::string HexDigest();

 private:
  void Block(const uint8_t* block);

  uint32_t state_[8];
  uint8_t buffer_[64];
  size_t buffered_ = 0;
  uint64_t total_bytes_ = 0;
};

// Lowercase hex SHA-256 of `data`.
std::string Sha256Hex(absl::string_view data);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_UTIL_SHA256_H_

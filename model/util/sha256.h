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
  enum class Implementation {
    kFastest,   // the CPU's SHA instructions where it has them (x86 SHA-NI), else portable
    kPortable,  // plain C++ (tests compare the two)
  };
  explicit Sha256(Implementation implementation = Implementation::kFastest);
  // Whether kFastest uses the CPU's SHA instructions on this machine.
  static bool HardwareAccelerated();
  void Update(absl::string_view data);
  // Finishes the hash; the object must not be updated afterwards.
  std::array<uint8_t, 32> Digest();
  std::string HexDigest();

 private:
  // Hashes `count` whole 64-byte blocks.
  void Blocks(const uint8_t* data, size_t count);

  const bool hardware_;
  uint32_t state_[8];
  uint8_t buffer_[64];
  size_t buffered_ = 0;
  uint64_t total_bytes_ = 0;
};

// Lowercase hex SHA-256 of `data`.
std::string Sha256Hex(absl::string_view data);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_UTIL_SHA256_H_

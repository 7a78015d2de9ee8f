#include "model/util/sha256.h"

#include <fstream>
#include <iterator>
#include <string>

#include "gtest/gtest.h"

namespace dtfcn {
namespace {

// Test vectors of FIPS 180-4 / NIST.
TEST(Sha256Test, KnownVectors) {
  EXPECT_EQ(Sha256Hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(Sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(Sha256Hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(Sha256Hex(std::string(1000000, 'a')),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

TEST(Sha256Test, IncrementalEqualsOneShot) {
  std::string data;
  for (int i = 0; i < 1000; ++i) data.push_back(static_cast<char>(i * 7));
  for (size_t split : {0, 1, 63, 64, 65, 500, 999}) {
    Sha256 h;
    h.Update(absl::string_view(data).substr(0, split));
    h.Update(absl::string_view(data).substr(split));
    EXPECT_EQ(h.HexDigest(), Sha256Hex(data)) << "split at " << split;
  }
}

std::string Hex(absl::string_view data, Sha256::Implementation implementation, size_t split = 0) {
  Sha256 h(implementation);
  h.Update(data.substr(0, split));
  h.Update(data.substr(split));
  return h.HexDigest();
}

TEST(Sha256Test, PortableKnownVectors) {
  EXPECT_EQ(Hex("abc", Sha256::Implementation::kPortable),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(Hex(std::string(1000000, 'a'), Sha256::Implementation::kPortable),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

// The SHA-instruction path (where the CPU has it) hashes every length and
// split as the portable code does: one and many blocks, partial blocks, and
// the padding block on its own.
TEST(Sha256Test, FastestEqualsPortable) {
  std::string data;
  uint32_t x = 12345;
  for (int i = 0; i < 70000; ++i) {
    x = x * 1103515245 + 12345;
    data.push_back(static_cast<char>(x >> 24));
  }
  for (size_t n : {0, 1, 55, 56, 63, 64, 65, 127, 128, 129, 1000, 4096, 70000}) {
    const absl::string_view d = absl::string_view(data).substr(0, n);
    for (size_t split : {size_t{0}, size_t{1}, n / 3, n}) {
      if (split > n) continue;
      EXPECT_EQ(Hex(d, Sha256::Implementation::kFastest, split), Hex(d, Sha256::Implementation::kPortable))
          << "n=" << n << " split=" << split;
    }
  }
}

#if defined(__x86_64__) && defined(__linux__)
// kFastest uses the SHA instructions exactly when the kernel reports them.
TEST(Sha256Test, UsesTheCpusShaInstructionsWhereThereAreAny) {
  std::ifstream cpuinfo("/proc/cpuinfo");
  const std::string text((std::istreambuf_iterator<char>(cpuinfo)), std::istreambuf_iterator<char>());
  ASSERT_FALSE(text.empty());
  EXPECT_EQ(Sha256::HardwareAccelerated(), text.find(" sha_ni") != std::string::npos);
}
#endif

}  // namespace
}  // namespace dtfcn

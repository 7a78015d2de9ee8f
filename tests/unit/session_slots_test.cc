#include "server/segmenter/session_slots.h"

#include "gtest/gtest.h"

namespace dtfcn::server {
namespace {

TEST(PeerHostTest, DropsThePort) {
  EXPECT_EQ(PeerHost("ipv4:127.0.0.1:54321"), "ipv4:127.0.0.1");
  EXPECT_EQ(PeerHost("ipv6:[::1]:8500"), "ipv6:[::1]");
  EXPECT_EQ(PeerHost("ipv6:[2001:db8::7]:1"), "ipv6:[2001:db8::7]");
  EXPECT_EQ(PeerHost("unix:/tmp/socket"), "unix:/tmp/socket");
  EXPECT_EQ(PeerHost("ipv4:"), "ipv4:");
}

TEST(SessionSlotsTest, EachHostHasItsOwnLimitWithinTheServerLimit) {
  SessionSlots slots(/*max_total=*/3, /*max_per_host=*/2);
  EXPECT_TRUE(slots.Acquire("a").ok());
  EXPECT_TRUE(slots.Acquire("a").ok());
  const absl::Status third = slots.Acquire("a");
  EXPECT_EQ(third.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(third.message().find("a already has 2 live sessions"), std::string::npos) << third.message();
  EXPECT_TRUE(slots.Acquire("b").ok()) << "another host has slots of its own";
  const absl::Status full = slots.Acquire("c");
  EXPECT_EQ(full.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(full.message().find("already has 3 live sessions (--max_streams)"), std::string::npos) << full.message();
  EXPECT_EQ(slots.live(), 3);
  slots.Release("a");
  EXPECT_EQ(slots.live(), 2);
  EXPECT_TRUE(slots.Acquire("c").ok());
  EXPECT_FALSE(slots.Acquire("a").ok()) << "the server is full again";
}

TEST(SessionSlotsTest, NoPerHostLimitWhenZero) {
  SessionSlots slots(5, 0);
  for (int i = 0; i < 5; ++i) EXPECT_TRUE(slots.Acquire("a").ok());
  EXPECT_FALSE(slots.Acquire("a").ok());
}

}  // namespace
}  // namespace dtfcn::server

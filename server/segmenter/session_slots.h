// Slots for live StreamSegment sessions: a limit for the whole server and
// one per client host, so that one runaway client cannot take every slot.
#ifndef DTFCN_SERVER_SEGMENTER_SESSION_SLOTS_H_
#define DTFCN_SERVER_SEGMENTER_SESSION_SLOTS_H_

#include <string>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/status/status.h"
#include "absl/strings/string_view.h"
#include "absl/synchronization/mutex.h"

namespace dtfcn::server {

// The host part of a gRPC peer string: "ipv4:127.0.0.1:5432" -> "ipv4:127.0.0.1",
// "ipv6:[::1]:5432" -> "ipv6:[::1]"; other forms (unix:...) unchanged.
std::string PeerHost(absl::string_view peer);

class SessionSlots {
 public:
  // max_per_host <= 0: no limit per host.
  SessionSlots(int max_total, int max_per_host) : max_total_(max_total), max_per_host_(max_per_host) {}

  // Takes a slot for a session from `host`, or RESOURCE_EXHAUSTED naming the limit.
  absl::Status Acquire(const std::string& host);
  void Release(const std::string& host);
  int live() const;

 private:
  const int max_total_, max_per_host_;
  mutable absl::Mutex mu_;
  int total_ ABSL_GUARDED_BY(mu_) = 0;
  absl::flat_hash_map<std::string, int> per_host_ ABSL_GUARDED_BY(mu_);
};

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_SEGMENTER_SESSION_SLOTS_H_

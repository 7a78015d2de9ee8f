#include "server/segmenter/session_slots.h"

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"

namespace dtfcn::server {

std::string PeerHost(absl::string_view peer) {
  if (!absl::StartsWith(peer, "ipv4:") && !absl::StartsWith(peer, "ipv6:")) return std::string(peer);
  const size_t colon = peer.rfind(':');
  return std::string(colon > 4 ? peer.substr(0, colon) : peer);
}

absl::Status SessionSlots::Acquire(const std::string& host) {
  absl::MutexLock lock(&mu_);
  if (total_ >= max_total_) {
    return absl::ResourceExhaustedError(absl::StrCat("the server already has ", max_total_,
                                                     " live sessions (--max_streams)"));
  }
  int& mine = per_host_[host];
  if (max_per_host_ > 0 && mine >= max_per_host_) {
    if (mine == 0) per_host_.erase(host);
    return absl::ResourceExhaustedError(absl::StrCat(host, " already has ", max_per_host_,
                                                     " live sessions on this server (--max_streams_per_peer)"));
  }
  ++mine;
  ++total_;
  return absl::OkStatus();
}

void SessionSlots::Release(const std::string& host) {
  absl::MutexLock lock(&mu_);
  --total_;
  auto it = per_host_.find(host);
  if (it != per_host_.end() && --it->second <= 0) per_host_.erase(it);
}

int SessionSlots::live() const {
  absl::MutexLock lock(&mu_);
  return total_;
}

}  // namespace dtfcn::server

#include "server/segmenter/stream_scheduler.h"

#include <algorithm>
#include <map>
#include <span>

#include "absl/time/clock.h"

namespace dtfcn::server {
namespace {
constexpr absl::Duration kIdleCheckInterval = absl::Milliseconds(250);
// Below this many sessions per thread a split step costs more than it saves
// (batched columns amortise the per-product overhead).
constexpr size_t kMinSessionsPerThread = 48;

// A step that fails (LibTorch threw) ends its sessions with INTERNAL; the
// scheduler and every other session go on.
void AdvanceAndNotify(std::span<StreamClient* const> clients, std::span<StreamSession* const> sessions) {
  const absl::Status status = AdvanceSessions(sessions);
  for (size_t i = 0; i < clients.size(); ++i) {
    if (status.ok()) {
      clients[i]->AfterStep(*sessions[i]);
    } else {
      clients[i]->Fail(status);
    }
  }
}
}  // namespace

StreamScheduler::StreamScheduler(int threads, ServerMetrics* metrics)
    : threads_(std::max(threads, 1)), metrics_(metrics), thread_([this] { Loop(); }) {}

StreamScheduler::~StreamScheduler() {
  {
    absl::MutexLock lock(&wake_mu_);
    exit_ = true;
  }
  thread_.join();
  // gRPC has run every reactor's OnDone() (and so Remove()) by now; clearing
  // under the lock lets ThreadSanitizer see that order too.
  absl::MutexLock lock(&mu_);
  entries_.clear();
}

void StreamScheduler::Add(StreamClient* client) {
  absl::MutexLock lock(&mu_);
  entries_[client];
}

void StreamScheduler::Attach(StreamClient* client, std::unique_ptr<StreamSession> session) {
  absl::MutexLock lock(&mu_);
  if (auto it = entries_.find(client); it != entries_.end()) it->second.session = std::move(session);
}

void StreamScheduler::Remove(StreamClient* client) {
  absl::MutexLock lock(&mu_);
  entries_.erase(client);
}

// The pointer is only a key: a client removed before the step is skipped.
void StreamScheduler::Wake(StreamClient* client) {
  absl::MutexLock lock(&wake_mu_);
  woken_.push_back(client);
}

void StreamScheduler::StopAll() {
  absl::MutexLock lock(&wake_mu_);
  stop_all_ = true;
}

void StreamScheduler::Loop() {
  absl::Time next_idle_check = absl::Now() + kIdleCheckInterval;
  auto has_work = +[](StreamScheduler* s) ABSL_EXCLUSIVE_LOCKS_REQUIRED(s->wake_mu_) {
    return s->exit_ || s->stop_all_ || !s->woken_.empty();
  };
  std::vector<StreamClient*> woken;
  while (true) {
    bool stop_all = false;
    woken.clear();
    {
      absl::MutexLock lock(&wake_mu_);
      wake_mu_.AwaitWithDeadline(absl::Condition(has_work, this), next_idle_check);
      if (exit_) return;
      std::swap(stop_all, stop_all_);
      woken.swap(woken_);
    }
    absl::MutexLock lock(&mu_);
    if (stop_all) {
      for (auto& [client, entry] : entries_) client->Stop();
    }
    if (!woken.empty()) Step(woken);
    const absl::Time now = absl::Now();
    if (now >= next_idle_check) {
      for (auto& [client, entry] : entries_) client->CheckIdle(now);
      next_idle_check = now + kIdleCheckInterval;
    }
  }
}

// One batched step per model version over every session that asked.
void StreamScheduler::Step(const std::vector<StreamClient*>& woken) {
  std::map<const StreamingModel*, std::vector<std::pair<StreamClient*, StreamSession*>>> groups;
  for (StreamClient* client : woken) {
    auto it = entries_.find(client);
    if (it == entries_.end() || it->second.session == nullptr || it->second.wanted) continue;
    it->second.wanted = true;  // once per step, however many wakes
    client->FeedInput(*it->second.session);
    groups[&it->second.session->model()].emplace_back(client, it->second.session.get());
  }
  std::vector<StreamClient*> clients;
  std::vector<StreamSession*> sessions;
  for (auto& [model, group] : groups) {
    clients.clear();
    sessions.clear();
    for (auto [client, session] : group) {
      clients.push_back(client);
      sessions.push_back(session);
      entries_[client].wanted = false;
    }
    if (metrics_ != nullptr) metrics_->RecordStreamStep(static_cast<int64_t>(sessions.size()));
    const size_t parts = std::clamp<size_t>(sessions.size() / kMinSessionsPerThread, 1, threads_);
    std::vector<std::thread> helpers;
    const size_t share = (sessions.size() + parts - 1) / parts;
    for (size_t p = 1; p < parts; ++p) {
      const size_t from = p * share, n = std::min(share, sessions.size() - from);
      helpers.emplace_back(AdvanceAndNotify, std::span(clients).subspan(from, n), std::span(sessions).subspan(from, n));
    }
    AdvanceAndNotify(std::span(clients).first(std::min(share, clients.size())),
                     std::span(sessions).first(std::min(share, sessions.size())));
    for (std::thread& h : helpers) h.join();
  }
}

}  // namespace dtfcn::server

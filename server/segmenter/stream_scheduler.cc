#include "server/segmenter/stream_scheduler.h"

#include <map>

#include "absl/time/clock.h"

namespace dtfcn::server {
namespace {
constexpr absl::Duration kIdleCheckInterval = absl::Milliseconds(250);
}  // namespace

StreamScheduler::StreamScheduler() : thread_([this] { Loop(); }) {}

StreamScheduler::~StreamScheduler() {
  {
    absl::MutexLock lock(&mu_);
    exit_ = true;
  }
  thread_.join();
}

void StreamScheduler::Add(StreamClient* client) {
  absl::MutexLock lock(&mu_);
  entries_.push_back({client, nullptr, false});
}

void StreamScheduler::Attach(StreamClient* client, std::unique_ptr<StreamSession> session) {
  absl::MutexLock lock(&mu_);
  for (Entry& e : entries_) {
    if (e.client == client) e.session = std::move(session);
  }
}

void StreamScheduler::Remove(StreamClient* client) {
  absl::MutexLock lock(&mu_);
  std::erase_if(entries_, [client](const Entry& e) { return e.client == client; });
}

void StreamScheduler::Wake(StreamClient* client) {
  absl::MutexLock lock(&mu_);
  for (Entry& e : entries_) {
    if (e.client == client) e.wanted = true;
  }
  any_wanted_ = true;
}

void StreamScheduler::StopAll() {
  absl::MutexLock lock(&mu_);
  stop_all_ = true;
}

void StreamScheduler::Loop() {
  absl::MutexLock lock(&mu_);
  absl::Time next_idle_check = absl::Now() + kIdleCheckInterval;
  auto has_work = +[](StreamScheduler* s) ABSL_EXCLUSIVE_LOCKS_REQUIRED(s->mu_) {
    return s->exit_ || s->any_wanted_ || s->stop_all_;
  };
  while (true) {
    mu_.AwaitWithDeadline(absl::Condition(has_work, this), next_idle_check);
    if (exit_) return;
    // Clients are called on this thread only, so they never race each other's callbacks here.
    if (stop_all_) {
      stop_all_ = false;
      for (Entry& e : entries_) e.client->Stop();
    }
    if (any_wanted_) Step();
    const absl::Time now = absl::Now();
    if (now >= next_idle_check) {
      for (Entry& e : entries_) e.client->CheckIdle(now);
      next_idle_check = now + kIdleCheckInterval;
    }
  }
}

// One batched step per model version over every session that asked.
void StreamScheduler::Step() {
  any_wanted_ = false;
  std::map<const StreamingModel*, std::vector<Entry*>> groups;
  for (Entry& e : entries_) {
    if (!e.wanted || e.session == nullptr) continue;
    e.wanted = false;
    e.client->FeedInput(*e.session);
    groups[&e.session->model()].push_back(&e);
  }
  std::vector<StreamSession*> sessions;
  for (auto& [model, group] : groups) {
    sessions.clear();
    for (Entry* e : group) sessions.push_back(e->session.get());
    AdvanceSessions(sessions);
    for (Entry* e : group) e->client->AfterStep(*e->session);
  }
}

}  // namespace dtfcn::server

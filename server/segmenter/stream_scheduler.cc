#include "server/segmenter/stream_scheduler.h"

#include <map>

namespace dtfcn::server {

StreamScheduler::StreamScheduler() : thread_([this] { Loop(); }) {}

StreamScheduler::~StreamScheduler() {
  {
    absl::MutexLock lock(&mu_);
    stop_ = true;
  }
  thread_.join();
}

void StreamScheduler::Add(StreamClient* client, std::unique_ptr<StreamSession> session) {
  absl::MutexLock lock(&mu_);
  entries_.push_back({client, std::move(session), false});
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

void StreamScheduler::Loop() {
  absl::MutexLock lock(&mu_);
  while (true) {
    mu_.Await(absl::Condition(
        +[](StreamScheduler* s) ABSL_EXCLUSIVE_LOCKS_REQUIRED(s->mu_) { return s->stop_ || s->any_wanted_; }, this));
    if (stop_) return;
    any_wanted_ = false;
    // One batched step per model version over every session that asked.
    std::map<const StreamingModel*, std::vector<Entry*>> groups;
    for (Entry& e : entries_) {
      if (!e.wanted) continue;
      e.wanted = false;
      e.client->FeedInput(*e.session);
      groups[&e.session->model()].push_back(&e);
    }
    for (auto& [model, group] : groups) {
      std::vector<StreamSession*> sessions;
      for (Entry* e : group) sessions.push_back(e->session.get());
      AdvanceSessions(sessions);
      for (Entry* e : group) e->client->AfterStep(*e->session);
    }
  }
}

}  // namespace dtfcn::server

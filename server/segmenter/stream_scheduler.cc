#include "server/segmenter/stream_scheduler.h"

#include <sched.h>
#include <time.h>

#include <algorithm>
#include <map>
#include <span>
#include <utility>

#include "absl/functional/function_ref.h"
#include "absl/time/clock.h"
#include "server/common/status_util.h"

namespace dtfcn::server {
namespace {

// CPU time (user + system) of every thread of the process so far.
absl::Duration ProcessCpuTime() {
  timespec t{};
  if (clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t) != 0) return absl::ZeroDuration();
  return absl::DurationFromTimespec(t);
}

// Cores the process may run on (taskset, a container's cpuset).
int UsableCores() {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof set, &set) != 0) return 1;
  return std::max(1, CPU_COUNT(&set));
}

// Below this many sessions per thread a split step costs more than it saves
// (batched columns amortise the per-product overhead).
constexpr size_t kMinSessionsPerThread = 48;

// Runs one client's reaction (`where`): an exception it lets out (a
// bad_alloc building its messages) ends that session with INTERNAL, counted;
// the scheduler and every other session go on. False if it threw.
bool React(StreamClient* client, ServerMetrics* metrics, const char* where, absl::FunctionRef<void()> reaction) {
  bool threw = false;
  const absl::Status status = StatusOfCall(
      where,
      [&] {
        reaction();
        return absl::OkStatus();
      },
      &threw);
  if (!threw) return true;
  if (metrics != nullptr) metrics->RecordInternalError(where);
  client->Fail(status);
  return false;
}

// A step that fails (LibTorch threw) ends its sessions with INTERNAL; the
// scheduler and every other session go on.
template <typename Stepped>
void AdvanceAndNotify(std::span<const Stepped> stepped, std::span<StreamSession* const> sessions,
                      ServerMetrics* metrics) {
  const absl::Status status = AdvanceSessions(sessions, StepBound::kOneSlice);
  for (size_t i = 0; i < stepped.size(); ++i) {
    StreamClient* client = stepped[i].client;
    if (status.ok()) {
      React(client, metrics, "stream output", [&] { client->AfterStep(stepped[i].performer, *sessions[i]); });
    } else {
      client->Fail(status);
    }
  }
}
}  // namespace

StreamScheduler::StreamScheduler(StreamSchedulerOptions options, ServerMetrics* metrics)
    : threads_(std::max(options.threads, 1)),
      step_interval_(std::max(options.step_interval, absl::ZeroDuration())),
      write_hand_over_grace_(std::max(options.write_hand_over_grace, absl::ZeroDuration())),
      metrics_(metrics),
      helpers_(threads_ - 1, threads_),
      window_cpu_start_(ProcessCpuTime()),
      cores_(UsableCores()),
      thread_([this] { Loop(); }) {}

StreamScheduler::~StreamScheduler() {
  {
    absl::MutexLock lock(&queue_mu_);
    exit_ = true;
  }
  thread_.join();
  // gRPC has run every reactor's OnDone() by now; the clients still here,
  // and those in commands never applied, are released with the members.
}

void StreamScheduler::Add(std::shared_ptr<StreamClient> client) {
  StreamClient* key = client.get();
  absl::MutexLock lock(&queue_mu_);
  commands_.push_back({.kind = Command::kAdd, .key = key, .client = std::move(client)});
}

void StreamScheduler::Attach(StreamClient* client, std::vector<std::unique_ptr<StreamSession>> sessions) {
  absl::MutexLock lock(&queue_mu_);
  commands_.push_back({.kind = Command::kAttach, .key = client, .sessions = std::move(sessions)});
}

void StreamScheduler::Remove(StreamClient* client) {
  absl::MutexLock lock(&queue_mu_);
  commands_.push_back({.kind = Command::kRemove, .key = client});
}

// Called for every message received: one short append.
void StreamScheduler::Wake(StreamClient* client) {
  const absl::Time at = absl::Now();
  absl::MutexLock lock(&queue_mu_);
  commands_.push_back({.kind = Command::kWake, .key = client, .at = at});
}

void StreamScheduler::StartHandedOverWrites() {
  if (!any_handed_over_.load(std::memory_order_acquire)) return;
  std::vector<std::shared_ptr<StreamClient>> clients;
  {
    absl::MutexLock lock(&writes_mu_);
    clients.swap(handed_over_);
    handed_over_since_ = absl::InfiniteFuture();
    any_handed_over_.store(false, std::memory_order_release);
  }
  for (const auto& client : clients) client->StartWrites();
  // The last reference to a client whose call ended may go here.
}

void StreamScheduler::StopAll() {
  absl::MutexLock lock(&queue_mu_);
  stop_all_ = true;
}

StreamLoad StreamScheduler::Load() const {
  absl::MutexLock lock(&load_mu_);
  return load_;
}

void StreamScheduler::MaybeCloseLoadWindow(absl::Time now) {
  const absl::Duration length = now - window_start_;
  if (length < kStreamLoadWindow) return;
  const absl::Duration cpu_now = ProcessCpuTime();
  const double scheduler_busy = std::min(1.0, absl::FDivDuration(window_busy_, length));
  const double cpu = std::min(1.0, absl::FDivDuration(cpu_now - window_cpu_start_, length * cores_));
  StreamLoad load{.busy = std::max(scheduler_busy, cpu),
                  .sessions = window_sessions_,
                  .warm_sessions = window_warm_sessions_,
                  .backlog = window_backlog_,
                  .window = window_id_};
  window_cpu_start_ = cpu_now;
  if (window_sessions_ > 0) {
    // Up at once, down by 10 % of the gap per window (a half-life of ~3.3 s).
    const double measured = load.busy / static_cast<double>(window_sessions_);
    busy_per_session_ = std::max(measured, 0.9 * busy_per_session_ + 0.1 * measured);
  }
  load.busy_per_session = busy_per_session_;
  {
    absl::MutexLock lock(&load_mu_);
    load_ = load;
  }
  if (metrics_ != nullptr) metrics_->SetStreamLoad(load.busy, absl::ToDoubleSeconds(load.backlog));
  ++window_id_;
  window_start_ = now;
  window_busy_ = window_backlog_ = absl::ZeroDuration();
  window_sessions_ = window_warm_sessions_ = 0;
}

void StreamScheduler::Loop() {
  absl::Time next_idle_check = absl::Now() + kStreamIdleCheckInterval;
  auto has_work = +[](StreamScheduler* s) ABSL_EXCLUSIVE_LOCKS_REQUIRED(s->queue_mu_) {
    return s->exit_ || s->stop_all_ || !s->commands_.empty();
  };
  auto must_stop = +[](StreamScheduler* s) ABSL_EXCLUSIVE_LOCKS_REQUIRED(s->queue_mu_) {
    return s->exit_ || s->stop_all_;
  };
  std::vector<Command> commands;
  std::vector<StreamClient*> woken;
  absl::Time next_step = absl::InfinitePast();
  while (true) {
    bool stop_all = false;
    // Only this thread hands writes over, so the deadline cannot come sooner while it waits.
    const absl::Time hand_over_deadline = HandOverDeadline();
    {
      absl::MutexLock lock(&queue_mu_);
      // Gather until the step is due; only stopping, or writes left too
      // long for gRPC's threads, cut the wait short.
      const absl::Time gather_until = std::min(next_step, hand_over_deadline);
      if (absl::Now() < gather_until) queue_mu_.AwaitWithDeadline(absl::Condition(must_stop, this), gather_until);
      if (absl::Now() >= next_step) {
        queue_mu_.AwaitWithDeadline(absl::Condition(has_work, this), std::min(next_idle_check, hand_over_deadline));
        commands.swap(commands_);
      }
      if (exit_) return;
      std::swap(stop_all, stop_all_);
    }
    woken.clear();
    Apply(commands, &woken);
    commands.clear();  // releases removed clients (a reactor may be deleted here)
    if (stop_all) {
      for (auto& [key, entry] : entries_) entry.client->Stop();
    }
    if (!woken.empty()) {
      const absl::Time step_start = absl::Now();
      next_step = step_start + step_interval_;
      Step(woken);
      const absl::Duration took = absl::Now() - step_start;
      window_busy_ += took;
      if (metrics_ != nullptr) metrics_->RecordStreamStepSeconds(absl::ToDoubleSeconds(took));
    }
    const absl::Time now = absl::Now();
    // No gRPC thread came by in time (little load): start the writes here.
    if (now >= HandOverDeadline()) StartHandedOverWrites();
    MaybeCloseLoadWindow(now);
    if (now >= next_idle_check) {
      for (auto& [key, entry] : entries_) entry.client->CheckIdle(now);
      next_idle_check = now + kStreamIdleCheckInterval;
    }
  }
}

void StreamScheduler::Apply(std::vector<Command>& commands, std::vector<StreamClient*>* woken) {
  for (Command& c : commands) {
    switch (c.kind) {
      case Command::kAdd:
        entries_[c.key].client = std::move(c.client);
        break;
      case Command::kAttach:
        if (auto it = entries_.find(c.key); it != entries_.end()) it->second.sessions = std::move(c.sessions);
        break;
      case Command::kWake:
        // Once per step, however many wakes; only clients with a session.
        if (auto it = entries_.find(c.key);
            it != entries_.end() && !it->second.sessions.empty() && !it->second.wanted) {
          it->second.wanted = true;
          it->second.woken_at = c.at;
          woken->push_back(c.key);
        }
        break;
      case Command::kRemove:
        if (auto it = entries_.find(c.key); it != entries_.end()) {
          c.client = std::move(it->second.client);  // released with the command, after the loop
          entries_.erase(it);
        }
        break;
    }
  }
}

// One batched step per model version over every session that asked; a
// stream's performers may use different versions.
void StreamScheduler::Step(const std::vector<StreamClient*>& woken) {
  std::map<const StreamingModel*, std::pair<std::vector<Stepped>, std::vector<StreamSession*>>> groups;
  std::vector<StreamClient*> stepped_clients;
  const absl::Time now = absl::Now();
  for (StreamClient* key : woken) {
    auto it = entries_.find(key);
    if (it == entries_.end()) continue;  // removed after its wake
    it->second.wanted = false;
    window_backlog_ = std::max(window_backlog_, now - it->second.woken_at);
    if (it->second.window != window_id_) {
      it->second.window = window_id_;
      window_sessions_ += static_cast<int64_t>(it->second.sessions.size());
      for (const auto& session : it->second.sessions) window_warm_sessions_ += session->frames_final() > 0;
    }
    const auto& sessions = it->second.sessions;
    bool fed = true;
    for (size_t p = 0; p < sessions.size() && fed; ++p) {
      fed = React(key, metrics_, "stream input", [&] { key->FeedInput(static_cast<int>(p), *sessions[p]); });
    }
    if (!fed) continue;  // failed: not stepped
    for (size_t p = 0; p < sessions.size(); ++p) {
      auto& [stepped, group_sessions] = groups[&sessions[p]->model()];
      stepped.push_back({.client = key, .performer = static_cast<int>(p)});
      group_sessions.push_back(sessions[p].get());
    }
    stepped_clients.push_back(key);
  }
  for (auto& [model, group] : groups) {
    if (metrics_ != nullptr) metrics_->RecordStreamStep(static_cast<int64_t>(group.second.size()));
    AdvanceGroup(group.first, group.second);
  }
  std::vector<std::shared_ptr<StreamClient>> writers;
  for (StreamClient* client : stepped_clients) {
    bool write = false;
    React(client, metrics_, "stream output", [&] { write = client->StepDone(); });
    if (write) writers.push_back(entries_.at(client).client);
  }
  HandOver(std::move(writers));
}

void StreamScheduler::HandOver(std::vector<std::shared_ptr<StreamClient>> writers) {
  if (writers.empty()) return;
  absl::MutexLock lock(&writes_mu_);
  if (handed_over_.empty()) handed_over_since_ = absl::Now();
  handed_over_.insert(handed_over_.end(), std::make_move_iterator(writers.begin()),
                      std::make_move_iterator(writers.end()));
  any_handed_over_.store(true, std::memory_order_release);
}

absl::Time StreamScheduler::HandOverDeadline() {
  absl::MutexLock lock(&writes_mu_);
  return handed_over_since_ + write_hand_over_grace_;
}

void StreamScheduler::AdvanceGroup(std::span<const Stepped> stepped, std::span<StreamSession* const> sessions) {
  const size_t parts = std::clamp<size_t>(sessions.size() / kMinSessionsPerThread, 1, threads_);
  const size_t share = (sessions.size() + parts - 1) / parts;
  {
    absl::MutexLock lock(&parts_mu_);
    parts_left_ = parts - 1;
  }
  for (size_t p = 1; p < parts; ++p) {
    const size_t from = p * share, n = std::min(share, sessions.size() - from);
    auto part = [this, stepped = stepped.subspan(from, n), sessions = sessions.subspan(from, n)] {
      AdvanceAndNotify(stepped, sessions, metrics_);
      absl::MutexLock lock(&parts_mu_);
      --parts_left_;
    };
    if (!helpers_.TrySchedule(part)) part();  // cannot happen: at most threads_ - 1 parts are queued
  }
  AdvanceAndNotify(stepped.first(std::min(share, stepped.size())), sessions.first(std::min(share, sessions.size())),
                   metrics_);
  absl::MutexLock lock(&parts_mu_);
  parts_mu_.Await(absl::Condition(
      +[](StreamScheduler* s) ABSL_EXCLUSIVE_LOCKS_REQUIRED(s->parts_mu_) { return s->parts_left_ == 0; }, this));
}

}  // namespace dtfcn::server

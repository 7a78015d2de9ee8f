#include "tests/load/live_load.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "server/common/tsan_handoff.h"

namespace dtfcn::load {

LiveSession::LiveSession(v1::Segmenter::Stub* stub, const LiveLoad* load, Clock::time_point start, int64_t frames)
    : load_(load), start_(start), frames_(frames) {
  v1::StreamSegmentRequest config;
  v1::StreamConfig* c = config.mutable_config();
  c->set_model(load->model);
  if (load->performers <= 1) {
    for (const std::string& j : load->take->joint_names) c->add_joint_names(j);
  } else {
    for (int p = 0; p < load->performers; ++p) {
      v1::StreamPerformer* performer = c->add_performers();
      performer->set_name("performer" + std::to_string(p));
      for (const std::string& j : load->take->joint_names) performer->add_joint_names(j);
    }
  }
  c->set_frame_rate(load->rate);
  stub->async()->StreamSegment(&context_, this);
  std::lock_guard lock(mu_);
  queue_.push_back(std::move(config));
  messages_sent_ = 1;
  writing_ = true;
  BeforeGrpcOperation(this);
  StartWrite(&queue_.front());
  StartRead(&response_);
  StartCall();
}

void LiveSession::Tick(Clock::time_point now, bool last) {
  std::lock_guard lock(mu_);
  if (closed_) return;
  int64_t due = static_cast<int64_t>(std::chrono::duration<double>(now - start_).count() * load_->rate);
  if (frames_ >= 0) due = std::min(due, frames_);
  const int64_t per_frame = int64_t{load_->take->num_joints()} * 3;
  const int chunk_frames = load_->chunk_frames;
  while (due - sent_ >= chunk_frames || (frames_ >= 0 && due == frames_ && sent_ < frames_)) {
    const int64_t n = std::min<int64_t>(chunk_frames, due - sent_);
    v1::StreamSegmentRequest chunk;
    chunk.mutable_frames()->set_first_frame(sent_);
    auto* positions = chunk.mutable_frames()->mutable_positions();
    for (int64_t i = 0; i < n; ++i) {
      for (int p = 0; p < std::max(1, load_->performers); ++p) {
        const int64_t f = (sent_ + i + int64_t{p} * 397) % load_->take->num_frames;  // performers out of step
        positions->Add(load_->take->positions.begin() + f * per_frame,
                       load_->take->positions.begin() + (f + 1) * per_frame);
      }
    }
    sent_ += n;
    ++messages_sent_;
    queue_.push_back(std::move(chunk));
    chunk_sent_at_.push_back(now);
  }
  if (last || (frames_ >= 0 && sent_ >= frames_)) closed_ = true;
  MaybeWrite();
}

void LiveSession::OnWriteDone(bool ok) {
  GrpcCallbackScope callback(this);
  std::lock_guard lock(mu_);
  writing_ = false;
  if (!ok) return;
  queue_.pop_front();
  MaybeWrite();
}

void LiveSession::OnReadDone(bool ok) {
  GrpcCallbackScope callback(this);
  if (!ok) return;
  const Clock::time_point now = Clock::now();
  {
    std::lock_guard lock(mu_);
    ++messages_received_;
    NoteReply(now);
  }
  if (response_.has_ready()) {
    lookahead_ = response_.ready().performers().empty() ? response_.ready().lookahead_frames()
                                                        : response_.ready().performers(0).lookahead_frames();
  }
  {
    std::lock_guard lock(mu_);
    if (response_.has_labels()) TimeLabels(response_.labels(), now);
    for (const v1::LabelUpdate& u : response_.label_updates().updates()) TimeLabels(u, now);
  }
  BeforeGrpcOperation(this);
  StartRead(&response_);
}

void LiveSession::TimeLabels(const v1::LabelUpdate& update, Clock::time_point now) {
  if (!update.final()) return;
  final_labels_ += update.labels_size();
  if (now < load_->measure_from || now >= load_->measure_until) return;
  const int64_t first = update.first_frame();
  for (int i = 0; i < update.labels_size(); ++i) {
    // The frame that makes this label final (the last frame, for the flushed tail).
    const int64_t needed = std::min(first + i + lookahead_, sent_ - 1);
    const double due = static_cast<double>(needed) / load_->rate;
    const double delay = std::chrono::duration<double>(now - start_).count() - due;
    delays_ms_.push_back(std::max(0.0, delay * 1000));
    const double captured = static_cast<double>(first + i) / load_->rate;
    label_delays_ms_.push_back(1000 * (std::chrono::duration<double>(now - start_).count() - captured));
    // Chunks are whole except perhaps the last, so the chunk index is needed / chunk_frames.
    const size_t chunk = static_cast<size_t>(needed / load_->chunk_frames);
    if (chunk < chunk_sent_at_.size()) {
      send_delays_ms_.push_back(
          std::max(0.0, std::chrono::duration<double, std::milli>(now - chunk_sent_at_[chunk]).count()));
    }
  }
}

void LiveSession::NoteReply(Clock::time_point now) {
  if (first_reply_ms_ < 0) first_reply_ms_ = std::chrono::duration<double, std::milli>(now - called_at_).count();
}

void LiveSession::OnDone(const grpc::Status& status) {
  InGrpcCallback(this);
  std::lock_guard lock(mu_);
  NoteReply(Clock::now());
  status_ = status;
  done_ = true;
  if (status.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED && final_labels_ == 0) {
    refused_ = true;
    refused_after_ms_ = first_reply_ms_;
    closed_ = true;  // Tick sends nothing more
    const auto& trailers = context_.GetServerTrailingMetadata();
    if (auto hint = trailers.find("dtfcn-retry-after-ms"); hint != trailers.end()) {
      retry_after_ = std::chrono::milliseconds(std::atoll(std::string(hint->second.data(), hint->second.size()).c_str()));
    }
  }
}

void LiveSession::MaybeWrite() {
  if (writing_) return;
  if (!queue_.empty()) {
    writing_ = true;
    BeforeGrpcOperation(this);
    StartWrite(&queue_.front());
  } else if (closed_ && !writes_done_) {
    writes_done_ = true;
    BeforeGrpcOperation(this);
    StartWritesDone();
  }
}

Percentiles Summarize(std::vector<double> v) {
  if (v.empty()) return {};
  std::sort(v.begin(), v.end());
  return {v[v.size() / 2], v[v.size() * 99 / 100], v.back()};
}

double CpuSeconds(pid_t pid) {
  std::FILE* f = std::fopen(("/proc/" + std::to_string(pid) + "/stat").c_str(), "r");
  if (f == nullptr) return 0;
  char buffer[4096];
  const size_t n = std::fread(buffer, 1, sizeof buffer - 1, f);
  std::fclose(f);
  buffer[n] = 0;
  // Fields after the parenthesised command name; utime and stime are the 14th and 15th.
  const char* p = std::strrchr(buffer, ')');
  if (p == nullptr) return 0;
  unsigned long utime = 0, stime = 0;
  std::sscanf(p + 2, "%*c %*d %*d %*d %*d %*d %*u %*u %*u %*u %*u %lu %lu", &utime, &stime);
  return static_cast<double>(utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

}  // namespace dtfcn::load

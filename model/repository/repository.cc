#include "model/repository/repository.h"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <set>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/time/time.h"
#include "model/util/file_util.h"
#include "model/util/status_macros.h"

namespace dtfcn {
namespace {

namespace fs = std::filesystem;

std::vector<int64_t> Aspired(const VersionPolicy& policy, const std::vector<int64_t>& versions) {
  switch (policy.kind) {
    case VersionPolicy::Kind::kAll:
      return versions;
    case VersionPolicy::Kind::kLatest: {
      const size_t n = std::min(versions.size(), static_cast<size_t>(std::max(policy.latest, 1)));
      return std::vector<int64_t>(versions.end() - static_cast<std::ptrdiff_t>(n), versions.end());
    }
    case VersionPolicy::Kind::kSpecific: {
      std::vector<int64_t> out;
      for (int64_t v : versions) {
        if (std::find(policy.specific.begin(), policy.specific.end(), v) != policy.specific.end()) out.push_back(v);
      }
      return out;
    }
  }
  return {};
}

// Changes whenever the package files are replaced, so a failed version is
// retried only after someone fixed it.
std::string FolderFingerprint(const fs::path& dir) {
  std::string fp;
  for (const char* file : {kModelCardFile, kWeightsFile}) {
    std::error_code ec;
    const auto size = fs::file_size(dir / file, ec);
    const auto time = fs::last_write_time(dir / file, ec);
    absl::StrAppend(&fp, file, ":", ec ? -1 : static_cast<int64_t>(size), ":",
                    ec ? 0 : time.time_since_epoch().count(), ";");
  }
  return fp;
}

}  // namespace

const char* VersionStateName(VersionState state) {
  switch (state) {
    case VersionState::kLoading: return "LOADING";
    case VersionState::kReady: return "READY";
    case VersionState::kError: return "ERROR";
  }
  return "UNKNOWN";
}

absl::StatusOr<VersionPolicy> ParseVersionPolicy(const std::string& text) {
  VersionPolicy policy;
  if (text == "latest" || text.empty()) return policy;
  if (text == "all") {
    policy.kind = VersionPolicy::Kind::kAll;
    return policy;
  }
  if (text.rfind("latest:", 0) == 0) {
    if (!absl::SimpleAtoi(text.substr(7), &policy.latest) || policy.latest < 1) {
      return absl::InvalidArgumentError(absl::StrCat("version policy '", text, "': latest:N needs N >= 1"));
    }
    return policy;
  }
  if (text.rfind("specific:", 0) == 0) {
    policy.kind = VersionPolicy::Kind::kSpecific;
    for (absl::string_view part : absl::StrSplit(text.substr(9), ',')) {
      int64_t v = 0;
      if (!absl::SimpleAtoi(part, &v) || v < 1) {
        return absl::InvalidArgumentError(absl::StrCat("version policy '", text, "': '", part, "' is not a version"));
      }
      policy.specific.push_back(v);
    }
    return policy;
  }
  return absl::InvalidArgumentError(
      absl::StrCat("unknown version policy '", text, "' (latest, latest:N, all, specific:V1,V2)"));
}

absl::StatusOr<std::shared_ptr<ServedVersion>> LoadServedVersion(const std::string& name, int64_t version,
                                                                 const std::string& path) {
  const auto start = std::chrono::steady_clock::now();
  ASSIGN_OR_RETURN(ModelBundle bundle, LoadPackage(path));
  auto served = std::make_shared<ServedVersion>();
  served->name = name;
  served->version = version;
  served->path = path;
  ASSIGN_OR_RETURN(const Architecture* architecture, FindArchitecture(bundle.card.architecture().name()));
  if (architecture->streams) {
    ASSIGN_OR_RETURN(served->streaming, StreamingModel::Create(bundle));
  }
  ASSIGN_OR_RETURN(served->servable, Servable::Create(std::move(bundle)));
  // Warm-up: the first forward creates oneDNN primitives; do it before traffic.
  MotionImage image;
  image.joints = served->servable->card().joint_names_size();
  image.frames = 2 * std::max<int64_t>(served->servable->card().architecture().lookahead_frames(), 16) + 1;
  image.data.assign(static_cast<size_t>(3 * image.joints * image.frames), 0.5f);
  ASSIGN_OR_RETURN(std::vector<float> probs, served->servable->Probabilities(image));
  for (float p : probs) {
    if (!std::isfinite(p)) return absl::InvalidArgumentError(absl::StrCat(path, ": warm-up gave non-finite outputs"));
  }
  served->load_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return served;
}

ModelRepository::ModelRepository(RepositoryOptions options) : options_(std::move(options)) {}

absl::StatusOr<std::unique_ptr<ModelRepository>> ModelRepository::Create(RepositoryOptions options) {
  if (options.base_path.empty()) return absl::InvalidArgumentError("model repository path is empty");
  if (std::error_code ec; !fs::is_directory(options.base_path, ec)) {
    return absl::NotFoundError(absl::StrCat("model repository ", options.base_path, " does not exist"));
  }
  if (!options.loader) options.loader = LoadServedVersion;
  std::unique_ptr<ModelRepository> repo(new ModelRepository(std::move(options)));
  RETURN_IF_ERROR(repo->PollOnce());
  if (repo->options_.poll_seconds > 0) repo->poller_ = std::thread([r = repo.get()] { r->PollLoop(); });
  return repo;
}

ModelRepository::~ModelRepository() {
  {
    absl::MutexLock lock(&mu_);
    stop_ = true;
  }
  if (poller_.joinable()) poller_.join();
}

void ModelRepository::PollLoop() {
  while (true) {
    {
      absl::MutexLock lock(&mu_);
      mu_.AwaitWithTimeout(absl::Condition(&stop_), absl::Seconds(options_.poll_seconds));
      if (stop_) return;
    }
    // A failed scan (e.g. the folder is briefly gone) keeps what is loaded.
    (void)PollOnce();
  }
}

absl::Status ModelRepository::PollOnce() {
  absl::MutexLock poll_lock(&poll_mu_);
  ASSIGN_OR_RETURN(const OnDisk on_disk, ScanRepository());
  for (const auto& [name, versions] : on_disk) {
    for (int64_t v : Aspired(options_.policy, versions)) LoadVersion(name, v);
  }
  UnloadUnwanted(on_disk);
  return absl::OkStatus();
}

absl::StatusOr<ModelRepository::OnDisk> ModelRepository::ScanRepository() const {
  std::error_code ec;
  if (!fs::is_directory(options_.base_path, ec)) {
    return absl::NotFoundError(absl::StrCat("model repository ", options_.base_path, " does not exist"));
  }
  OnDisk on_disk;
  for (const std::string& name : SubfolderNames(options_.base_path)) {
    if (name.empty() || name[0] == '.') continue;
    on_disk[name] = ListVersions((fs::path(options_.base_path) / name).string());
  }
  return on_disk;
}

void ModelRepository::LoadVersion(const std::string& name, int64_t v) {
  const fs::path dir = fs::path(options_.base_path) / name / std::to_string(v);
  const std::string fingerprint = FolderFingerprint(dir);
  {
    absl::MutexLock lock(&mu_);
    auto& entry = models_[name][v];
    if (entry.status.state == VersionState::kReady) return;
    // A version that failed is tried again only when its files change.
    if (entry.status.state == VersionState::kError && entry.fingerprint == fingerprint) return;
    entry.status = {v, VersionState::kLoading, ""};
    entry.fingerprint = fingerprint;
  }
  const auto start = std::chrono::steady_clock::now();
  absl::StatusOr<std::shared_ptr<ServedVersion>> loaded = options_.loader(name, v, dir.string());
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (options_.on_load) options_.on_load(name, v, loaded.status(), seconds);
  absl::MutexLock lock(&mu_);
  auto& entry = models_[name][v];
  if (loaded.ok()) {
    entry.status = {v, VersionState::kReady, ""};
    entry.served = *std::move(loaded);
  } else {
    entry.status = {v, VersionState::kError, std::string(loaded.status().message())};
    entry.served.reset();
  }
}

// A version the policy no longer wants goes once a wanted one is ready, or
// at once when its folder is gone. Requests holding it keep it alive.
void ModelRepository::UnloadUnwanted(const OnDisk& on_disk) {
  std::vector<std::pair<std::string, int64_t>> unloaded;
  {
    absl::MutexLock lock(&mu_);
    for (auto model_it = models_.begin(); model_it != models_.end();) {
      const std::string& name = model_it->first;
      auto& versions = model_it->second;
      const auto disk_it = on_disk.find(name);
      const std::vector<int64_t> present = disk_it == on_disk.end() ? std::vector<int64_t>{} : disk_it->second;
      const std::vector<int64_t> aspired = Aspired(options_.policy, present);
      bool aspired_ready = false;
      for (int64_t v : aspired) {
        auto it = versions.find(v);
        aspired_ready |= it != versions.end() && it->second.status.state == VersionState::kReady;
      }
      for (auto it = versions.begin(); it != versions.end();) {
        const int64_t v = it->first;
        const bool wanted = std::find(aspired.begin(), aspired.end(), v) != aspired.end();
        const bool exists = std::find(present.begin(), present.end(), v) != present.end();
        const bool serving = it->second.status.state == VersionState::kReady;
        if (!wanted && (!exists || aspired_ready || !serving)) {
          if (serving) unloaded.emplace_back(name, v);
          it = versions.erase(it);
        } else {
          ++it;
        }
      }
      model_it = versions.empty() && disk_it == on_disk.end() ? models_.erase(model_it) : std::next(model_it);
    }
  }
  if (options_.on_unload) {
    for (const auto& [name, v] : unloaded) options_.on_unload(name, v);
  }
}

absl::StatusOr<std::shared_ptr<const ServedVersion>> ModelRepository::Get(const std::string& requested,
                                                                          int64_t version) const {
  absl::MutexLock lock(&mu_);
  std::string name = requested;
  if (name.empty()) {
    if (models_.size() != 1) {
      return absl::InvalidArgumentError(absl::StrCat("no model named and the server has ", models_.size(),
                                                     " models; name one"));
    }
    name = models_.begin()->first;
  }
  auto model = models_.find(name);
  if (model == models_.end()) return absl::NotFoundError(absl::StrCat("unknown model '", name, "'"));
  if (version > 0) {
    auto it = model->second.find(version);
    if (it == model->second.end()) {
      return absl::NotFoundError(absl::StrCat("model '", name, "' has no version ", version, " loaded"));
    }
    if (it->second.status.state != VersionState::kReady) {
      return absl::FailedPreconditionError(absl::StrCat("model '", name, "' version ", version, " is ",
                                                        VersionStateName(it->second.status.state),
                                                        it->second.status.reason.empty() ? "" : ": ",
                                                        it->second.status.reason));
    }
    return it->second.served;
  }
  for (auto it = model->second.rbegin(); it != model->second.rend(); ++it) {
    if (it->second.status.state == VersionState::kReady) return it->second.served;
  }
  return absl::FailedPreconditionError(absl::StrCat("model '", name, "' has no ready version yet"));
}

std::vector<ModelStatus> ModelRepository::List() const {
  absl::MutexLock lock(&mu_);
  std::vector<ModelStatus> out;
  for (const auto& [name, versions] : models_) {
    ModelStatus status{name, {}};
    for (const auto& [v, entry] : versions) status.versions.push_back(entry.status);
    out.push_back(std::move(status));
  }
  return out;
}

bool ModelRepository::AnyReady() const {
  absl::MutexLock lock(&mu_);
  for (const auto& [name, versions] : models_) {
    for (const auto& [v, entry] : versions) {
      if (entry.status.state == VersionState::kReady) return true;
    }
  }
  return false;
}

}  // namespace dtfcn

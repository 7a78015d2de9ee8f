#include "model/package/package.h"

#include <torch/torch.h>

#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <sstream>

#include <unistd.h>

#include "absl/container/flat_hash_set.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "google/protobuf/util/json_util.h"
#include "model/util/crash_point.h"
#include "model/util/file_util.h"
#include "model/util/status_macros.h"

namespace dtfcn {
namespace {

namespace fs = std::filesystem;

std::map<std::string, std::vector<int64_t>> ParameterShapes(torch::nn::Module& module) {
  std::map<std::string, std::vector<int64_t>> shapes;
  for (const auto& item : module.named_parameters()) shapes[item.key()] = item.value().sizes().vec();
  return shapes;
}

std::string ShapeString(const std::vector<int64_t>& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) absl::StrAppend(&s, i ? ", " : "", shape[i]);
  return s + "]";
}

}  // namespace

absl::Status ValidateCard(const v1::ModelCard& card) {
  const auto& a = card.architecture();
  if (card.label_names_size() < 2) return absl::InvalidArgumentError("model card has fewer than 2 label_names");
  if (card.joint_names().empty()) return absl::InvalidArgumentError("model card has no joint_names");
  if (a.num_classes() != card.label_names_size()) {
    return absl::InvalidArgumentError(absl::StrCat("architecture.num_classes ", a.num_classes(), " but ",
                                                   card.label_names_size(), " label_names"));
  }
  if (a.num_joints() != card.joint_names_size()) {
    return absl::InvalidArgumentError(absl::StrCat("architecture.num_joints ", a.num_joints(), " but ",
                                                   card.joint_names_size(), " joint_names"));
  }
  absl::flat_hash_set<std::string> seen;
  for (const std::string& joint : card.joint_names()) {
    if (!seen.insert(joint).second) return absl::InvalidArgumentError(absl::StrCat("joint '", joint, "' listed twice"));
  }
  if (!(card.frame_rate() > 0) || !std::isfinite(card.frame_rate())) {
    return absl::InvalidArgumentError("model card frame_rate must be positive");
  }
  v1::ArchitectureConfig completed = a;
  RETURN_IF_ERROR(CompleteArchitecture(&completed));
  if (completed.lookahead_frames() != a.lookahead_frames()) {
    return absl::InvalidArgumentError(absl::StrCat("model card lookahead_frames ", a.lookahead_frames(),
                                                   " but the architecture implies ", completed.lookahead_frames()));
  }
  return StatsFromProto(card.normalization(), card.joint_names_size()).status();
}

std::string CardToJson(const v1::ModelCard& card) {
  std::string json;
  google::protobuf::util::JsonPrintOptions options;
  options.add_whitespace = true;
  options.preserve_proto_field_names = true;
  (void)google::protobuf::util::MessageToJsonString(card, &json, options);
  return json;
}

absl::StatusOr<v1::ModelCard> CardFromJson(const std::string& json, const std::string& source) {
  v1::ModelCard card;
  if (auto s = google::protobuf::util::JsonStringToMessage(json, &card); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(source, ": ", s.ToString()));
  }
  return card;
}

absl::Status SavePackage(const std::string& dir, const ModelBundle& bundle) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create ", dir, ": ", ec.message()));
  std::ostringstream weights;
  try {
    torch::serialize::OutputArchive archive;
    bundle.network->module()->save(archive);
    archive.save_to(weights);
  } catch (const c10::Error& e) {
    return absl::InternalError(absl::StrCat("cannot serialise weights: ", e.what_without_backtrace()));
  } catch (const std::exception& e) {
    return absl::InternalError(absl::StrCat("cannot serialise weights: ", e.what()));
  }
  RETURN_IF_ERROR(WriteFileAtomically((fs::path(dir) / kWeightsFile).string(), weights.str()));
  CrashPoint("package.weights_saved");
  return WriteFileAtomically((fs::path(dir) / kModelCardFile).string(), CardToJson(bundle.card));
}

absl::StatusOr<ModelBundle> LoadPackage(const std::string& dir) {
  const std::string card_path = (fs::path(dir) / kModelCardFile).string();
  const std::string weights_path = (fs::path(dir) / kWeightsFile).string();
  ASSIGN_OR_RETURN(std::string json, ReadFile(card_path, int64_t{64} << 20));
  ModelBundle bundle;
  ASSIGN_OR_RETURN(bundle.card, CardFromJson(json, card_path));
  if (absl::Status s = ValidateCard(bundle.card); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(card_path, ": ", s.message()));
  }
  ASSIGN_OR_RETURN(bundle.stats, StatsFromProto(bundle.card.normalization(), bundle.card.joint_names_size()));
  ASSIGN_OR_RETURN(bundle.network, CreateNetwork(bundle.card.architecture()));
  ASSIGN_OR_RETURN(std::string weights, ReadFile(weights_path));
  torch::nn::Module& module = *bundle.network->module();
  const auto expected = ParameterShapes(module);
  try {
    torch::serialize::InputArchive archive;
    std::istringstream in(weights);
    archive.load_from(in);
    module.load(archive);
  } catch (const c10::Error& e) {
    return absl::InvalidArgumentError(absl::StrCat(weights_path, " does not match the model card's ",
                                                   bundle.card.architecture().name(),
                                                   " architecture: ", e.what_without_backtrace()));
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(weights_path, " cannot be read: ", e.what()));
  }
  // Module::load replaces tensors without checking shapes: compare them.
  for (const auto& [name, shape] : ParameterShapes(module)) {
    if (expected.at(name) != shape) {
      return absl::InvalidArgumentError(absl::StrCat(weights_path, ": parameter ", name, " has shape ",
                                                     ShapeString(shape), ", the model card implies ",
                                                     ShapeString(expected.at(name))));
    }
  }
  for (const auto& p : module.parameters()) {
    if (!torch::isfinite(p).all().item<bool>()) {
      return absl::InvalidArgumentError(absl::StrCat(weights_path, " contains non-finite weights"));
    }
  }
  module.eval();
  return bundle;
}

std::vector<int64_t> ListVersions(const std::string& model_dir) {
  std::vector<int64_t> versions;
  for (const std::string& name : SubfolderNames(model_dir)) {
    int64_t v = 0;
    if (!name.empty() && name.find_first_not_of("0123456789") == std::string::npos && absl::SimpleAtoi(name, &v) &&
        v > 0) {
      versions.push_back(v);
    }
  }
  std::sort(versions.begin(), versions.end());
  return versions;
}

absl::StatusOr<int64_t> PublishPackage(const std::string& model_dir, ModelBundle& bundle) {
  std::error_code ec;
  fs::create_directories(model_dir, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create ", model_dir, ": ", ec.message()));
  static std::atomic<int> counter{0};
  for (int attempt = 0; attempt < 100; ++attempt) {
    const std::vector<int64_t> versions = ListVersions(model_dir);
    const int64_t latest = versions.empty() ? 0 : versions.back();
    const int64_t version = latest + 1;
    bundle.card.set_version(version);
    bundle.card.set_parent_version(latest);
    // The repository serves the model under its folder's name; a card published without one takes it.
    if (bundle.card.model_name().empty()) {
      const fs::path dir = fs::path(model_dir).lexically_normal();
      bundle.card.set_model_name((dir.has_filename() ? dir : dir.parent_path()).filename().string());
    }
    // Non-numeric, so the repository never takes it for a version.
    const std::string tmp = (fs::path(model_dir) / absl::StrCat(".publish-", ::getpid(), "-", counter++)).string();
    fs::remove_all(tmp, ec);
    if (absl::Status s = SavePackage(tmp, bundle); !s.ok()) {
      fs::remove_all(tmp, ec);
      return s;
    }
    RETURN_IF_ERROR(SyncDirectory(tmp));
    const std::string target = (fs::path(model_dir) / std::to_string(version)).string();
    CrashPoint("publish.before_rename");
    if (::rename(tmp.c_str(), target.c_str()) == 0) {
      CrashPoint("publish.after_rename");
      RETURN_IF_ERROR(SyncDirectory(model_dir));
      return version;
    }
    const int err = errno;
    fs::remove_all(tmp, ec);
    if (err != EEXIST && err != ENOTEMPTY) {
      return absl::InternalError(absl::StrCat("cannot rename ", tmp, " to ", target, ": ", std::strerror(err)));
    }
    // Another publisher took this number: try the next one.
  }
  return absl::AbortedError(absl::StrCat("could not find a free version number in ", model_dir));
}

}  // namespace dtfcn

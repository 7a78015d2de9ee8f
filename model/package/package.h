// Model packages: <dir>/model_card.json (dtfcn.v1.ModelCard as JSON) and
// <dir>/weights.pt (LibTorch archive of the network's parameters), and their
// atomic publication as numbered versions of a model folder.
#ifndef DTFCN_MODEL_PACKAGE_PACKAGE_H_
#define DTFCN_MODEL_PACKAGE_PACKAGE_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "dtfcn/v1/model.pb.h"
#include "model/encode/encode.h"
#include "model/nets/networks.h"

namespace dtfcn {

inline constexpr char kModelCardFile[] = "model_card.json";
inline constexpr char kWeightsFile[] = "weights.pt";

// A trained network with everything needed to serve it.
struct ModelBundle {
  v1::ModelCard card;
  NormalizationStats stats;  // = card.normalization, decoded
  std::unique_ptr<Network> network;
};

// Checks that a card is complete and self-consistent: known architecture,
// labels and joints matching its sizes, normalisation sizes, frame rate.
absl::Status ValidateCard(const v1::ModelCard& card);

std::string CardToJson(const v1::ModelCard& card);
absl::StatusOr<v1::ModelCard> CardFromJson(const std::string& json, const std::string& source);

// Writes the two files into `dir` (created if missing), each atomically.
absl::Status SavePackage(const std::string& dir, const ModelBundle& bundle);

// Loads and validates a package: the card must validate, and the weights
// must have exactly the parameter names and shapes the card's architecture
// implies (INVALID_ARGUMENT naming the mismatch otherwise).
absl::StatusOr<ModelBundle> LoadPackage(const std::string& dir);

// Numeric version folders of a model folder, ascending. A missing folder has none.
std::vector<int64_t> ListVersions(const std::string& model_dir);

// Publishes the bundle as the next version of `model_dir`: written into a
// hidden temporary sibling, fsynced, then renamed to its number, so a
// half-written package is never visible as a version. Sets card.version and
// card.parent_version (the latest version before it, 0 if none) and returns
// the new version.
absl::StatusOr<int64_t> PublishPackage(const std::string& model_dir, ModelBundle& bundle);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_PACKAGE_PACKAGE_H_

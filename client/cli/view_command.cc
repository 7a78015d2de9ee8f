#include "client/cli/view_command.h"

#include <sqlite3.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>

#include "absl/strings/escaping.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_replace.h"
#include "client/cli/exit_code.h"
#include "client/cli/ingest_command.h"
#include "client/cli/render_command.h"
#include "model/encode/body.h"
#include "model/io/dataset.h"
#include "model/io/labels.h"
#include "model/io/motion_file.h"
#include "model/io/motion_proto.h"
#include "model/util/file_util.h"
#include "model/util/sqlite.h"
#include "model/util/status_macros.h"

namespace dtfcn::cli {

// The page templates (view/take.html, view/index.html, embedded at build time).
extern const char kTakePage[];
extern const char kIndexPage[];

namespace {

namespace fs = std::filesystem;

constexpr int16_t kMissing = std::numeric_limits<int16_t>::min();  // a point without data in a frame

// A JSON string, safe inside <script>: no "</script>" can close it early.
std::string Quote(absl::string_view s) {
  std::string out = "\"";
  for (unsigned char c : s) {
    if (c == '"' || c == '\\') {
      absl::StrAppend(&out, "\\", std::string(1, static_cast<char>(c)));
    } else if (c < 0x20 || c == '<' || c == '>' || c == '&') {
      absl::StrAppend(&out, absl::StrFormat("\\u%04x", c));
    } else {
      out += static_cast<char>(c);
    }
  }
  return out + "\"";
}

std::string QuoteList(const std::vector<std::string>& names) {
  std::string out = "[";
  for (size_t i = 0; i < names.size(); ++i) absl::StrAppend(&out, i ? "," : "", Quote(names[i]));
  return out + "]";
}

template <typename T>
std::string Base64Of(const std::vector<T>& values) {
  return absl::Base64Escape(absl::string_view(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(T)));
}

// Positions of a take's points (and the canonical points over them), as
// 16-bit steps of one box around every finite value: a tenth of a
// millimetre in a 6 m volume, a quarter of a float's size in the page.
struct Quantizer {
  double lo[3], hi[3];
  double step = 1;
  explicit Quantizer(const std::vector<float>& xyz) {
    for (int a = 0; a < 3; ++a) lo[a] = std::numeric_limits<double>::max(), hi[a] = std::numeric_limits<double>::lowest();
    for (size_t i = 0; i < xyz.size(); ++i) {
      if (!std::isfinite(xyz[i])) continue;
      lo[i % 3] = std::min<double>(lo[i % 3], xyz[i]);
      hi[i % 3] = std::max<double>(hi[i % 3], xyz[i]);
    }
    double range = 0;
    for (int a = 0; a < 3; ++a) {
      if (lo[a] > hi[a]) lo[a] = hi[a] = 0;
      range = std::max(range, hi[a] - lo[a]);
    }
    step = range > 0 ? range / 65000 : 1;
  }
  int16_t Of(float v, int axis) const {
    if (!std::isfinite(v)) return kMissing;
    return static_cast<int16_t>(std::lround((v - lo[axis]) / step) - 32500);
  }
  std::vector<int16_t> Encode(const std::vector<float>& xyz) const {
    std::vector<int16_t> out(xyz.size());
    for (size_t i = 0; i < xyz.size(); ++i) out[i] = Of(xyz[i], static_cast<int>(i % 3));
    return out;
  }
  // value = q * scale + offset, as the page decodes it.
  std::string Json(const std::string& data, int up) const {
    double extent = 0;
    for (int a = 0; a < 3; ++a) extent = std::max(extent, hi[a] - lo[a]);
    return absl::StrCat("{\"scale\":", step, ",\"offset\":[", lo[0] + 32500 * step, ",", lo[1] + 32500 * step, ",",
                        lo[2] + 32500 * step, "],\"center\":[", (lo[0] + hi[0]) / 2, ",", (lo[1] + hi[1]) / 2, ",",
                        (lo[2] + hi[2]) / 2, "],\"extent\":", extent > 0 ? extent : 1, ",\"floor\":", lo[up],
                        ",\"data\":\"", data, "\"}");
  }
};

// Runs of equal labels: [label, start, end] (label -1 frames are left out).
std::vector<std::array<int64_t, 3>> Runs(const std::vector<int>& labels) {
  std::vector<std::array<int64_t, 3>> runs;
  for (int64_t t = 0; t < static_cast<int64_t>(labels.size());) {
    int64_t end = t;
    while (end < static_cast<int64_t>(labels.size()) && labels[end] == labels[t]) ++end;
    if (labels[t] >= 0) runs.push_back({labels[t], t, end});
    t = end;
  }
  return runs;
}

// Markers of a take without a skeleton: the canonical points a skeleton map
// finds among them, in the rig's coordinates, per frame (NaN where a point
// has no data), and the axis that points up. Empty when no map fits.
struct CanonicalOverlay {
  std::vector<float> xyz;
  int up = 2;
};
CanonicalOverlay CanonicalPointsOf(const Motion& take, const std::string& map_name) {
  CanonicalOverlay overlay;
  std::unique_ptr<SkeletonMap> map;
  if (!ChoosesMapAutomatically(map_name)) {
    auto parsed = SkeletonMapFromSpec(map_name, "the server's skeleton map");
    if (parsed.ok()) map = std::make_unique<SkeletonMap>(*std::move(parsed));
  }
  const Motion with_ends = WithEndSitesAsJoints(take);
  const Motion& motion = with_ends;
  auto mapper = BodyMapper::Create(motion.joint_names, motion.unusable_joints, map.get(), motion.parents);
  if (!mapper.ok()) return overlay;
  const int J = motion.num_joints(), P = static_cast<int>(CanonicalPoints().size());
  std::vector<uint8_t> present(static_cast<size_t>(motion.num_frames) * J, 1);
  for (const MotionGap& gap : motion.gaps) {
    for (int64_t t = gap.start; t < gap.start + gap.frames && t < motion.num_frames; ++t) present[t * J + gap.joint] = 0;
  }
  overlay.xyz.resize(static_cast<size_t>(motion.num_frames) * P * 3);
  bool up_found = false;
  for (int64_t t = 0; t < motion.num_frames; ++t) {
    float* out = overlay.xyz.data() + t * P * 3;
    mapper->RigPoints(motion.positions.data() + t * J * 3, present.data() + t * J, out);
    // Up: the axis along which the pelvis is furthest from the ankles, in
    // the first frame that has all three.
    if (!up_found && std::isfinite(out[0]) && std::isfinite(out[5 * 3]) && std::isfinite(out[6 * 3])) {
      double best = 0;
      for (int a = 0; a < 3; ++a) {
        const double v = out[a] - 0.5 * (out[5 * 3 + a] + out[6 * 3 + a]);
        if (std::abs(v) > std::abs(best)) best = v, overlay.up = a;
      }
      up_found = true;
    }
  }
  return overlay;
}

// Pairs of CanonicalPoints() indices drawn as the canonical skeleton.
constexpr char kCanonicalBones[] =
    "[[0,1],[0,2],[1,3],[3,5],[5,7],[2,4],[4,6],[6,8],[0,9],[9,10],[10,11],[10,12],[12,14],[14,16],[10,13],"
    "[13,15],[15,17]]";

// A take's summary for the index page.
struct TakeSummary {
  std::string name, page, file, model;
  int64_t version = 0;
  double duration = 0, unknown = 0;
  std::map<std::string, double> shares;  // label -> share of the frames
};

struct TakePage {
  std::string html;
  TakeSummary summary;
  size_t segments = 0;
};

absl::StatusOr<TakePage> MakeTakePage(const std::string& file, const std::string& page_name,
                                      const ViewCommandOptions& options, client::SegmenterClient& segmenter,
                                      bool use_labels_path) {
  ASSIGN_OR_RETURN(const Motion motion, ReadMotionFile(file, {.asf_path = options.asf}));
  if (motion.num_frames == 0) return absl::InvalidArgumentError(absl::StrCat(file, " has no frames"));
  v1::SegmentRequest request;
  request.set_model(options.model);
  request.set_skeleton_map(options.skeleton_map);
  request.set_include_probabilities(true);
  ASSIGN_OR_RETURN(std::string bytes, ReadFile(file));
  RETURN_IF_ERROR(SetMotionFile(file, std::move(bytes), request.mutable_motion(), options.asf));
  ASSIGN_OR_RETURN(v1::SegmentResponse response, segmenter.Segment(request));
  const int64_t T = motion.num_frames;
  if (response.frame_labels_size() != T) {
    return absl::InternalError(absl::StrCat(file, ": the server labelled ", response.frame_labels_size(),
                                            " frames, the file has ", T));
  }

  // Labels: the model's, then the reserved ones the answer uses.
  std::vector<std::string> names(response.probabilities().label_names().begin(),
                                 response.probabilities().label_names().end());
  auto index_of = [&](const std::string& name) {
    auto at = std::find(names.begin(), names.end(), name);
    if (at == names.end()) at = names.insert(names.end(), name);
    return static_cast<int>(at - names.begin());
  };
  std::string segments = "[";
  TakeSummary summary;
  for (const v1::Segment& s : response.segments()) {
    absl::StrAppend(&segments, segments.size() > 1 ? "," : "", "[", index_of(s.label()), ",", s.start_frame(), ",",
                    s.end_frame(), ",", s.confidence(), "]");
    summary.shares[s.label()] += static_cast<double>(s.end_frame() - s.start_frame()) / T;
  }
  segments += "]";

  // Confidence: the probability of the frame's label (its largest when the
  // label is unknown or no_data), 0..255.
  const int K = response.probabilities().num_labels();
  const int64_t rows = K > 0 ? response.probabilities().values_size() / K : 0;
  std::vector<uint8_t> confidence(static_cast<size_t>(T), 0);
  for (int64_t t = 0; t < T && rows > 0; ++t) {
    const float* p = response.probabilities().values().data() + (t * rows / T) * K;
    const int label = index_of(response.frame_labels(static_cast<int>(t)));
    const float value = label < K ? p[label] : *std::max_element(p, p + K);
    confidence[t] = static_cast<uint8_t>(std::lround(255 * std::clamp(value, 0.0f, 1.0f)));
  }

  // The truth: a label file, or the C3D's foot events.
  std::string truth = "null";
  ASSIGN_OR_RETURN(const LabelSet label_set, LabelSet::Create(names));
  absl::StatusOr<std::vector<int>> true_labels = absl::NotFoundError("none");
  std::string truth_source;
  if (use_labels_path && options.labels_path == kLabelsFromEvents) {
    ASSIGN_OR_RETURN(true_labels, GaitStepLabelsOfFile(file, label_set));  // asked for: its errors count
    truth_source = "the file's foot events";
  } else if (use_labels_path && !options.labels_path.empty()) {
    true_labels = ReadTrueLabels(file, options.labels_path, T, label_set);
    if (!true_labels.ok()) return true_labels.status();
    truth_source = options.labels_path;
  } else if (MotionFormatOf(file).value_or(MotionFormat::kBvh) == MotionFormat::kC3d) {
    true_labels = GaitStepLabelsOfFile(file, label_set);
    truth_source = "the file's foot events";
  }
  if (true_labels.ok()) {
    truth = absl::StrCat("{\"source\":", Quote(truth_source), ",\"segments\":[");
    bool first = true;
    for (const auto& [label, start, end] : Runs(*true_labels)) {
      absl::StrAppend(&truth, first ? "" : ",", "[", label, ",", start, ",", end, "]");
      first = false;
    }
    truth += "]}";
  }

  // The points: a skeleton's joints (with parents), or markers with the
  // canonical points a skeleton map finds among them.
  CanonicalOverlay overlay;
  int up = 1;  // BVH: +Y up
  std::vector<float> positions = motion.positions;
  for (const MotionGap& gap : motion.gaps) {
    for (int64_t t = gap.start; t < gap.start + gap.frames && t < T; ++t) {
      for (int a = 0; a < 3; ++a) positions[(t * motion.num_joints() + gap.joint) * 3 + a] = NAN;
    }
  }
  if (motion.parents.empty()) {
    overlay = CanonicalPointsOf(motion, response.skeleton_map());
    up = overlay.up;
  }
  const Quantizer quantizer(positions);
  std::string canonical = "null";
  if (!overlay.xyz.empty()) {
    canonical = absl::StrCat("{\"names\":", QuoteList(CanonicalPoints()), ",\"bones\":", kCanonicalBones,
                             ",\"data\":\"", Base64Of(quantizer.Encode(overlay.xyz)), "\"}");
  }
  std::string novelty = "null";
  if (response.frame_novelty_size() == T) {
    novelty = Quote(Base64Of(std::vector<float>(response.frame_novelty().begin(), response.frame_novelty().end())));
  }
  std::string parents = "[";
  for (size_t j = 0; j < motion.parents.size(); ++j) absl::StrAppend(&parents, j ? "," : "", motion.parents[j]);
  parents += "]";

  const std::string name = fs::path(file).filename().string();
  const std::string data = absl::StrCat(
      "{\"name\":", Quote(name), ",\"file\":", Quote(file), ",\"frame_rate\":", motion.frame_rate,
      ",\"num_frames\":", T, ",\"model\":", Quote(response.model()), ",\"version\":", response.version(),
      ",\"skeleton_map\":", Quote(response.skeleton_map()), ",\"labels\":", QuoteList(names),
      ",\"segments\":", segments, ",\"truth\":", truth, ",\"joints\":", QuoteList(motion.joint_names),
      ",\"parents\":", parents, ",\"up\":", up, ",\"points\":", quantizer.Json(Base64Of(quantizer.Encode(positions)), up),
      ",\"canonical\":", canonical, ",\"confidence\":", Quote(Base64Of(confidence)), ",\"novelty\":", novelty,
      ",\"novelty_threshold\":", response.novelty_threshold(), "}");

  TakePage page;
  page.html = absl::StrReplaceAll(kTakePage, {{"__TITLE__", name}, {"__DATA__", data}});
  page.segments = static_cast<size_t>(response.segments_size());
  summary.name = name;
  summary.page = page_name;
  summary.file = file;
  summary.model = response.model();
  summary.version = response.version();
  summary.duration = T / motion.frame_rate;
  summary.unknown = summary.shares.count(kUnknownLabel) ? summary.shares[kUnknownLabel] : 0;
  page.summary = std::move(summary);
  return page;
}

std::string IndexPage(const std::string& title, const std::vector<TakeSummary>& takes) {
  std::string data = absl::StrCat("{\"title\":", Quote(title), ",\"takes\":[");
  for (size_t i = 0; i < takes.size(); ++i) {
    const TakeSummary& t = takes[i];
    std::string shares = "{";
    for (const auto& [label, share] : t.shares) absl::StrAppend(&shares, shares.size() > 1 ? "," : "", Quote(label), ":", share);
    shares += "}";
    absl::StrAppend(&data, i ? "," : "", "{\"name\":", Quote(t.name), ",\"page\":", Quote(t.page),
                    ",\"file\":", Quote(t.file), ",\"model\":", Quote(t.model), ",\"version\":", t.version,
                    ",\"duration\":", t.duration, ",\"unknown\":", t.unknown, ",\"shares\":", shares, "}");
  }
  data += "]}";
  return absl::StrReplaceAll(kIndexPage, {{"__TITLE__", title}, {"__DATA__", data}});
}

// The takes of an ingested database: its takes table's files, in order.
absl::StatusOr<std::vector<std::string>> TakesOfDatabase(const std::string& path) {
  sqlite3* raw = nullptr;
  const int rc = sqlite3_open_v2(path.c_str(), &raw, SQLITE_OPEN_READONLY, nullptr);
  std::unique_ptr<sqlite3, int (*)(sqlite3*)> db(raw, sqlite3_close);
  if (rc != SQLITE_OK) return sqlite::StatusOf(rc, path, "open", sqlite3_errstr(rc));
  sqlite::Statement select(db.get(), "SELECT file FROM takes ORDER BY file");
  if (!select.ok()) return sqlite::LastError(db.get(), path, "read the takes (is it a dtfcn ingest database?)");
  std::vector<std::string> files;
  while (select.Step() == SQLITE_ROW) files.push_back(select.ColumnBytes(0));
  return files;
}

// The deepest folder holding every file (the root of a database's takes).
std::string CommonFolder(const std::vector<std::string>& files) {
  if (files.empty()) return "";
  fs::path common = fs::path(files[0]).parent_path();
  for (const std::string& f : files) {
    while (!common.empty() && fs::path(f).parent_path().string().rfind(common.string(), 0) != 0) {
      common = common.parent_path();
    }
  }
  return common.string();
}

// A page's file name: the take's path under the collection, '/' as "__".
std::string PageName(const std::string& file, const std::string& root) {
  std::string relative = root.empty() ? fs::path(file).filename().string() : fs::relative(file, root).string();
  if (relative.empty() || relative.rfind("..", 0) == 0) relative = fs::path(file).filename().string();
  return absl::StrCat(absl::StrReplaceAll(relative, {{"/", "__"}}), ".html");
}

}  // namespace

absl::Status RunView(const std::vector<std::string>& operands, const ViewCommandOptions& options, std::ostream& out) {
  if (operands.empty()) return UsageError("usage: dtfcn view FILE...|FOLDER|DB.sqlite --out DIR [--model M]");
  if (options.out_dir.empty()) return UsageError("view needs --out DIR for the pages");
  std::vector<std::string> files = operands;
  std::string root, title;
  std::error_code ec;
  const bool collection = operands.size() == 1 && (fs::is_directory(operands[0], ec) ||
                                                   absl::EndsWith(operands[0], ".sqlite") || absl::EndsWith(operands[0], ".sqlite3") ||
                                                   absl::EndsWith(operands[0], ".db"));
  if (collection && fs::is_directory(operands[0], ec)) {
    root = operands[0];
    files = ListTakes(root);
    title = absl::StrCat("takes under ", root);
  } else if (collection) {
    ASSIGN_OR_RETURN(files, TakesOfDatabase(operands[0]));
    root = CommonFolder(files);
    title = absl::StrCat("takes of ", operands[0]);
  }
  if (collection && files.empty()) return absl::NotFoundError(absl::StrCat(operands[0], " has no BVH, C3D or AMC takes"));
  if (!options.labels_path.empty() && files.size() != 1) {
    return UsageError("--labels gives one take's true labels: view that take alone");
  }
  fs::create_directories(options.out_dir, ec);
  if (ec) return absl::PermissionDeniedError(absl::StrCat("cannot create ", options.out_dir, ": ", ec.message()));
  ASSIGN_OR_RETURN(client::SegmenterClient segmenter, client::SegmenterClient::Create(options.server));

  std::vector<TakeSummary> summaries;
  std::vector<std::string> failures;
  for (const std::string& file : files) {
    const std::string page_name = PageName(file, root);
    absl::StatusOr<TakePage> page = MakeTakePage(file, page_name, options, segmenter, !collection);
    absl::Status written = page.ok() ? WriteFileAtomically((fs::path(options.out_dir) / page_name).string(), page->html)
                                     : page.status();
    if (!written.ok()) {
      if (!collection) return written;
      failures.push_back(absl::StrCat(file, ": ", written.message()));
      continue;
    }
    out << "wrote " << (fs::path(options.out_dir) / page_name).string() << " (" << page->summary.name << ", "
        << page->segments << " segments)\n";
    summaries.push_back(page->summary);
  }
  if (collection) {
    const std::string index = (fs::path(options.out_dir) / "index.html").string();
    RETURN_IF_ERROR(WriteFileAtomically(index, IndexPage(title, summaries)));
    out << "wrote " << index << " (" << summaries.size() << " takes)\n";
  }
  for (const std::string& f : failures) out << "failed: " << f << "\n";
  if (!failures.empty()) {
    return absl::AbortedError(absl::StrCat(failures.size(), " of ", files.size(), " takes failed (listed above)"));
  }
  return absl::OkStatus();
}

}  // namespace dtfcn::cli

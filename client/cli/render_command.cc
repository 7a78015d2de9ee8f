#include "client/cli/render_command.h"

#include <cairo/cairo.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "client/cli/exit_code.h"
#include "model/io/dataset.h"
#include "model/io/labels.h"
#include "model/io/motion_file.h"
#include "model/io/motion_proto.h"
#include "model/util/file_util.h"
#include "model/util/status_macros.h"

namespace dtfcn::cli {
namespace {

constexpr int kJointRows = 6, kBarHeight = 22, kMargin = 90, kGap = 6, kLegendRow = 22;

// Ten distinguishable colours (label i uses entry i mod 10).
constexpr std::array<std::array<double, 3>, 10> kPalette = {{{0.12, 0.47, 0.71}, {1.00, 0.50, 0.05},
                                                             {0.17, 0.63, 0.17}, {0.84, 0.15, 0.16},
                                                             {0.58, 0.40, 0.74}, {0.55, 0.34, 0.29},
                                                             {0.89, 0.47, 0.76}, {0.50, 0.50, 0.50},
                                                             {0.74, 0.74, 0.13}, {0.09, 0.75, 0.81}}};

struct SurfaceDeleter {
  void operator()(cairo_surface_t* s) const { cairo_surface_destroy(s); }
};
struct ContextDeleter {
  void operator()(cairo_t* c) const { cairo_destroy(c); }
};

// Frames the server labelled unknown (kUnknownLabel) are dark grey.
void SetColor(cairo_t* cr, int label, const LabelSet& label_set) {
  if (label_set.name(label) == kUnknownLabel) return cairo_set_source_rgb(cr, 0.25, 0.25, 0.25);
  const auto& c = kPalette[static_cast<size_t>(label) % kPalette.size()];
  cairo_set_source_rgb(cr, c[0], c[1], c[2]);
}

// One bar of per-frame labels, `columns` wide, frames binned like the image.
void DrawBar(cairo_t* cr, const std::vector<int>& labels, const LabelSet& label_set, int columns, int64_t frames,
             double y, const char* title) {
  cairo_set_source_rgb(cr, 0, 0, 0);
  cairo_move_to(cr, 6, y + kBarHeight - 7);
  cairo_show_text(cr, title);
  for (int x = 0; x < columns; ++x) {
    const int64_t f = std::min<int64_t>(frames - 1, static_cast<int64_t>(x) * frames / columns);
    SetColor(cr, labels[static_cast<size_t>(f)], label_set);
    cairo_rectangle(cr, kMargin + x, y, 1, kBarHeight);
    cairo_fill(cr);
  }
}


// The model's per-frame labels of the take, and its label names (into
// `names`); frames the server flags unknown are `unknown`, a name added last.
absl::StatusOr<std::vector<int>> PredictedLabels(const std::string& file, const RenderCommandOptions& options,
                                                 std::vector<std::string>* names) {
  ASSIGN_OR_RETURN(client::SegmenterClient segmenter, client::SegmenterClient::Create(options.server));
  ASSIGN_OR_RETURN(v1::ModelCard card, segmenter.GetModel(options.model, 0));
  names->assign(card.label_names().begin(), card.label_names().end());
  v1::SegmentRequest request;
  request.set_model(options.model);
  request.set_skeleton_map(options.skeleton_map);
  ASSIGN_OR_RETURN(std::string bytes, ReadFile(file));
  RETURN_IF_ERROR(SetMotionFile(file, std::move(bytes), request.mutable_motion(), options.asf));
  ASSIGN_OR_RETURN(v1::SegmentResponse response, segmenter.Segment(request));
  std::vector<int> predicted;
  for (const std::string& l : response.frame_labels()) {
    predicted.push_back(static_cast<int>(std::find(names->begin(), names->end(), l) - names->begin()));
  }
  if (std::find(response.frame_unknown().begin(), response.frame_unknown().end(), true) != response.frame_unknown().end()) {
    auto at = std::find(names->begin(), names->end(), kUnknownLabel);
    if (at == names->end()) at = names->insert(names->end(), kUnknownLabel);
    const int unknown = static_cast<int>(at - names->begin());
    for (int t = 0; t < response.frame_unknown_size(); ++t) {
      if (response.frame_unknown(t)) predicted[t] = unknown;
    }
  }
  return predicted;
}

// The motion image (Fig. 4): a row band per joint, a column per (sampled)
// frame, the root-relative position's axes as RGB, each axis scaled to [0, 1] over the take.
void DrawMotionImage(cairo_surface_t* surface, const Motion& motion, int columns) {
  const int J = motion.num_joints();
  const int64_t T = motion.num_frames;
  std::array<float, 3> lo{}, hi{};
  lo.fill(std::numeric_limits<float>::max());
  hi.fill(std::numeric_limits<float>::lowest());
  auto rel = [&](int64_t t, int j, int a) {
    return motion.positions[(t * J + j) * 3 + a] - motion.positions[(t * J) * 3 + a];
  };
  for (int64_t t = 0; t < T; ++t) {
    for (int j = 0; j < J; ++j) {
      for (int a = 0; a < 3; ++a) {
        lo[a] = std::min(lo[a], rel(t, j, a));
        hi[a] = std::max(hi[a], rel(t, j, a));
      }
    }
  }
  cairo_surface_flush(surface);
  unsigned char* pixels = cairo_image_surface_get_data(surface);
  const int stride = cairo_image_surface_get_stride(surface);
  for (int x = 0; x < columns; ++x) {
    const int64_t t = std::min<int64_t>(T - 1, static_cast<int64_t>(x) * T / columns);
    for (int j = 0; j < J; ++j) {
      uint8_t rgb[3];
      for (int a = 0; a < 3; ++a) {
        const float span = hi[a] - lo[a];
        rgb[a] = static_cast<uint8_t>(std::lround(255.0f * (span > 0 ? (rel(t, j, a) - lo[a]) / span : 0.5f)));
      }
      for (int r = 0; r < kJointRows; ++r) {
        uint32_t* p = reinterpret_cast<uint32_t*>(pixels + (kGap + j * kJointRows + r) * stride) + kMargin + x;
        *p = (uint32_t{rgb[0]} << 16) | (uint32_t{rgb[1]} << 8) | rgb[2];
      }
    }
  }
  cairo_surface_mark_dirty(surface);
}

// A swatch and the name of every label, wrapped to the picture's width.
void DrawLegend(cairo_t* cr, const LabelSet& label_set, double top, int width) {
  double x = kMargin, y = top;
  for (int k = 0; k < label_set.size(); ++k) {
    cairo_text_extents_t extents;
    cairo_text_extents(cr, label_set.name(k).c_str(), &extents);
    if (x + 18 + extents.x_advance > width && x > kMargin) {
      x = kMargin;
      y += kLegendRow;
    }
    SetColor(cr, k, label_set);
    cairo_rectangle(cr, x, y + 4, 12, 12);
    cairo_fill(cr);
    cairo_set_source_rgb(cr, 0, 0, 0);
    cairo_move_to(cr, x + 16, y + 15);
    cairo_show_text(cr, label_set.name(k).c_str());
    x += 16 + extents.x_advance + 14;
  }
}

}  // namespace

// The true per-frame labels from a .segments or .frames file of the take's `frames` frames.
absl::StatusOr<std::vector<int>> ReadTrueLabels(const std::string& file, const std::string& labels_path, int64_t frames,
                                                const LabelSet& label_set) {
  ASSIGN_OR_RETURN(const std::string text, ReadFile(labels_path));
  std::vector<int> truth;
  if (absl::EndsWith(labels_path, ".frames")) {
    ASSIGN_OR_RETURN(truth, ParseFramesText(text, labels_path, label_set));
  } else {
    ASSIGN_OR_RETURN(auto segments, ParseSegmentsText(text, labels_path, label_set));
    auto expanded = SegmentsToFrames(segments, frames, label_set.size());
    if (!expanded.ok()) {
      return absl::Status(expanded.status().code(), absl::StrCat(labels_path, ": ", expanded.status().message(),
                                                                 " (are these the labels of ", file, "?)"));
    }
    truth = *std::move(expanded);
  }
  if (static_cast<int64_t>(truth.size()) != frames) {
    return absl::InvalidArgumentError(absl::StrCat(labels_path, " has ", truth.size(), " frames, ", file, " has ", frames));
  }
  return truth;
}

absl::Status RunRender(const std::string& file, const RenderCommandOptions& options, std::ostream& out) {
  if (options.out_path.empty()) return UsageError("render needs -o FILE.png (or --out)");
  ASSIGN_OR_RETURN(const Motion motion, ReadMotionFile(file, {.asf_path = options.asf}));
  if (motion.num_frames == 0) return absl::InvalidArgumentError(absl::StrCat(file, " has no frames"));
  const int J = motion.num_joints();
  const int64_t T = motion.num_frames;

  // Label names: the model's when it predicts, else the paper's ten.
  std::vector<std::string> names = PaperLabelNames();
  std::vector<int> predicted, truth;
  if (!options.model.empty()) {
    ASSIGN_OR_RETURN(predicted, PredictedLabels(file, options, &names));
  }
  ASSIGN_OR_RETURN(const LabelSet label_set, LabelSet::Create(names));
  if (options.labels_path == kLabelsFromEvents) {
    ASSIGN_OR_RETURN(truth, GaitStepLabelsOfFile(file, label_set));
  } else if (!options.labels_path.empty()) {
    ASSIGN_OR_RETURN(truth, ReadTrueLabels(file, options.labels_path, T, label_set));
  }

  const int columns = static_cast<int>(std::min<int64_t>(T, options.max_width));
  const int bars = (truth.empty() ? 0 : 1) + (predicted.empty() ? 0 : 1);
  const int legend_y = kGap + J * kJointRows + bars * (kBarHeight + kGap) + kGap;
  const int width = kMargin + columns + kGap, height = legend_y + 2 * kLegendRow;
  std::unique_ptr<cairo_surface_t, SurfaceDeleter> surface(
      cairo_image_surface_create(CAIRO_FORMAT_RGB24, width, height));
  std::unique_ptr<cairo_t, ContextDeleter> cr(cairo_create(surface.get()));
  cairo_set_source_rgb(cr.get(), 1, 1, 1);
  cairo_paint(cr.get());
  cairo_select_font_face(cr.get(), "sans-serif", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr.get(), 12);

  DrawMotionImage(surface.get(), motion, columns);
  cairo_set_source_rgb(cr.get(), 0, 0, 0);
  cairo_move_to(cr.get(), 6, kGap + J * kJointRows / 2.0);
  cairo_show_text(cr.get(), absl::StrCat(J, " joints").c_str());
  double y = kGap + J * kJointRows + kGap;
  if (!truth.empty()) {
    DrawBar(cr.get(), truth, label_set, columns, T, y, "true labels");
    y += kBarHeight + kGap;
  }
  if (!predicted.empty()) DrawBar(cr.get(), predicted, label_set, columns, T, y, "predicted");
  DrawLegend(cr.get(), label_set, legend_y, width);

  cairo_surface_flush(surface.get());
  if (cairo_surface_write_to_png(surface.get(), options.out_path.c_str()) != CAIRO_STATUS_SUCCESS) {
    return absl::UnavailableError(absl::StrCat("cannot write ", options.out_path));
  }
  out << "wrote " << options.out_path << " (" << width << " x " << height << " pixels: " << T << " frames in "
      << columns << " columns, " << J << " joints" << (truth.empty() ? "" : ", true labels")
      << (predicted.empty() ? "" : ", predicted labels") << ")\n";
  return absl::OkStatus();
}

}  // namespace dtfcn::cli

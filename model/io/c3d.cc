#include "model/io/c3d.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <optional>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "model/util/file_util.h"
#include "model/util/status_macros.h"

namespace dtfcn {
namespace {

constexpr int64_t kBlock = 512;
constexpr uint8_t kHeaderKey = 0x50;
constexpr double kMaxEventSeconds = 1e7;

// Decodes 16-bit integers and 32-bit floats of one processor type.
class Decoder {
 public:
  explicit Decoder(C3dProcessor processor) : processor_(processor) {}

  int16_t Int16(const uint8_t* p) const {
    const uint16_t v = processor_ == C3dProcessor::kMips ? uint16_t(p[0] << 8 | p[1])
                                                         : uint16_t(p[1] << 8 | p[0]);
    return static_cast<int16_t>(v);
  }
  uint16_t Uint16(const uint8_t* p) const { return static_cast<uint16_t>(Int16(p)); }

  float Float(const uint8_t* p) const {
    uint32_t bits;
    switch (processor_) {
      case C3dProcessor::kIntel:
        bits = uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24;
        return std::bit_cast<float>(bits);
      case C3dProcessor::kMips:
        bits = uint32_t(p[3]) | uint32_t(p[2]) << 8 | uint32_t(p[1]) << 16 | uint32_t(p[0]) << 24;
        return std::bit_cast<float>(bits);
      case C3dProcessor::kDec:
        // VAX F_floating: the 16-bit word holding sign and exponent comes
        // first, and with the same bits the value is a quarter of IEEE's
        // (exponent bias 128 instead of 127, hidden bit 0.1 instead of 1.).
        bits = uint32_t(p[2]) | uint32_t(p[3]) << 8 | uint32_t(p[0]) << 16 | uint32_t(p[1]) << 24;
        return std::bit_cast<float>(bits) / 4.0f;
    }
    return 0;
  }

 private:
  C3dProcessor processor_;
};

class Encoder {
 public:
  explicit Encoder(C3dProcessor processor) : processor_(processor) {}
  void Int16(int16_t value, std::string* out) const {
    const uint16_t v = static_cast<uint16_t>(value);
    if (processor_ == C3dProcessor::kMips) {
      out->push_back(char(v >> 8));
      out->push_back(char(v & 0xff));
    } else {
      out->push_back(char(v & 0xff));
      out->push_back(char(v >> 8));
    }
  }
  void Float(float value, std::string* out) const {
    if (processor_ == C3dProcessor::kDec) value *= 4.0f;
    const uint32_t b = std::bit_cast<uint32_t>(value);
    const uint8_t le[4] = {uint8_t(b), uint8_t(b >> 8), uint8_t(b >> 16), uint8_t(b >> 24)};
    const int order[3][4] = {{0, 1, 2, 3}, {2, 3, 0, 1}, {3, 2, 1, 0}};
    const int* o = order[processor_ == C3dProcessor::kIntel ? 0 : processor_ == C3dProcessor::kDec ? 1 : 2];
    for (int i = 0; i < 4; ++i) out->push_back(char(le[o[i]]));
  }

 private:
  C3dProcessor processor_;
};

// A count or block number from a numeric parameter: int16 values are stored
// signed but mean 0..65535; a float's value must be a whole number in that
// range. nullopt for anything else (never a cast out of range).
std::optional<int64_t> UnsignedWord(double v) {
  if (!(v >= -32768 && v <= 65535) || v != std::floor(v)) return std::nullopt;
  return v < 0 ? static_cast<int64_t>(v) + 65536 : static_cast<int64_t>(v);
}

std::string TrimBlanks(absl::string_view s) {
  while (!s.empty() && (s.back() == ' ' || s.back() == '\0')) s.remove_suffix(1);
  return std::string(absl::StripLeadingAsciiWhitespace(s));
}

class Parser {
 public:
  Parser(absl::string_view bytes, absl::string_view source, const C3dReadOptions& options)
      : data_(reinterpret_cast<const uint8_t*>(bytes.data())),
        size_(static_cast<int64_t>(bytes.size())),
        source_(source),
        options_(options) {}

  absl::StatusOr<C3dFile> Parse() {
    if (size_ < kBlock) {
      return Error(0, absl::StrCat("is ", size_, " bytes, shorter than the 512-byte header"));
    }
    if (data_[1] != kHeaderKey) {
      return Error(1, absl::StrFormat("header key is 0x%02x, not 0x50: not a C3D file", data_[1]));
    }
    const int64_t parameter_block = data_[0];
    if (parameter_block < 2) {
      return Error(0, absl::StrCat("parameter section block ", parameter_block,
                                   " lies inside the header (must be >= 2)"));
    }
    parameter_start_ = (parameter_block - 1) * kBlock;
    if (parameter_start_ + 4 > size_) {
      return Error(0, absl::StrCat("parameter section block ", parameter_block, " starts past the end of the ",
                                   size_, "-byte file"));
    }
    const uint8_t processor = data_[parameter_start_ + 3];
    if (processor < 84 || processor > 86) {
      return Error(parameter_start_ + 3,
                   absl::StrCat("processor type ", int(processor), " is none of 84 (Intel), 85 (DEC), 86 (MIPS)"));
    }
    file_.processor = static_cast<C3dProcessor>(processor);
    decoder_.emplace(file_.processor);
    RETURN_IF_ERROR(ParseParameters());
    RETURN_IF_ERROR(ParseHeaderAndPointParameters());
    ClassifyPoints();
    RETURN_IF_ERROR(ParseEvents());
    RETURN_IF_ERROR(ParsePointData());
    return std::move(file_);
  }

 private:
  absl::Status Error(int64_t offset, absl::string_view what) const {
    return absl::InvalidArgumentError(absl::StrCat(source_, ": byte ", offset, ": ", what));
  }
  absl::Status ParameterError(absl::string_view group, absl::string_view name, absl::string_view what) const {
    return absl::InvalidArgumentError(absl::StrCat(source_, ": parameter ", group, ":", name, " ", what));
  }

  int16_t HeaderInt16(int word) const { return decoder_->Int16(data_ + 2 * (word - 1)); }
  float HeaderFloat(int word) const { return decoder_->Float(data_ + 2 * (word - 1)); }

  absl::Status ParseParameters() {
    const int64_t blocks = data_[parameter_start_ + 2];
    const int64_t end = std::min(size_, parameter_start_ + std::max<int64_t>(blocks, 1) * kBlock);
    struct Group {
      int id;
      std::string name;
    };
    std::vector<Group> groups;
    std::vector<int> parameter_group_ids;
    int64_t pos = parameter_start_ + 4;
    while (true) {
      if (pos + 2 > end) {
        return Error(pos, absl::StrCat("parameter record runs past the end of the parameter section (byte ", end, ")"));
      }
      const int name_length = std::abs(static_cast<int8_t>(data_[pos]));
      const int id = static_cast<int8_t>(data_[pos + 1]);
      if (name_length == 0 || id == 0) break;  // end of the parameters
      const int64_t name_at = pos + 2;
      const int64_t offset_at = name_at + name_length;
      if (offset_at + 2 > end) return Error(pos, "parameter name runs past the end of the parameter section");
      std::string name = absl::AsciiStrToUpper(
          absl::string_view(reinterpret_cast<const char*>(data_ + name_at), name_length));
      const int next_offset = decoder_->Int16(data_ + offset_at);
      int64_t p = offset_at + 2;
      if (id < 0) {
        // A group: description length and description.
        if (p + 1 > end) return Error(p, absl::StrCat("group ", name, " runs past the end of the parameter section"));
        groups.push_back({-id, std::move(name)});
      } else {
        C3dParameter parameter;
        parameter.name = std::move(name);
        RETURN_IF_ERROR(ParseParameterValue(p, end, &parameter));
        file_.parameters.push_back(std::move(parameter));
        parameter_group_ids.push_back(id);
      }
      if (next_offset == 0) break;  // the last record
      const int64_t next = offset_at + next_offset;
      // Records only move forward, so a bad offset cannot loop.
      if (next < offset_at + 2 || next > end) {
        return Error(offset_at, absl::StrCat("offset to the next parameter record (", next_offset,
                                             ") points to byte ", next, ", outside ", offset_at + 2, "..", end));
      }
      pos = next;
    }
    for (size_t i = 0; i < file_.parameters.size(); ++i) {
      auto it = std::find_if(groups.begin(), groups.end(),
                             [&](const Group& g) { return g.id == parameter_group_ids[i]; });
      if (it == groups.end()) {
        return absl::InvalidArgumentError(absl::StrCat(source_, ": parameter ", file_.parameters[i].name,
                                                       " belongs to group ", parameter_group_ids[i],
                                                       ", which the file does not define"));
      }
      file_.parameters[i].group = it->name;
    }
    return absl::OkStatus();
  }

  absl::Status ParseParameterValue(int64_t p, int64_t end, C3dParameter* parameter) {
    if (p + 2 > end) return Error(p, absl::StrCat("parameter ", parameter->name, " runs past the end of the parameter section"));
    parameter->type = static_cast<int8_t>(data_[p]);
    const int num_dims = static_cast<int8_t>(data_[p + 1]);
    p += 2;
    if (parameter->type != -1 && parameter->type != 1 && parameter->type != 2 && parameter->type != 4) {
      return Error(p - 2, absl::StrCat("parameter ", parameter->name, " has data type ", parameter->type,
                                       ", none of -1 (char), 1 (byte), 2 (int16), 4 (float)"));
    }
    if (num_dims < 0 || num_dims > 7) {
      return Error(p - 1, absl::StrCat("parameter ", parameter->name, " has ", num_dims, " dimensions (0..7 allowed)"));
    }
    if (p + num_dims > end) return Error(p, absl::StrCat("parameter ", parameter->name, " dimensions run past the end"));
    int64_t count = 1;
    for (int d = 0; d < num_dims; ++d) {
      parameter->dims.push_back(data_[p + d]);
      count *= data_[p + d];
    }
    p += num_dims;
    const int element_size = std::abs(parameter->type);
    // count <= 255^7 fits in int64, and the bytes must lie inside the section.
    if (count > (end - p) / element_size) {
      return Error(p, absl::StrCat("parameter ", parameter->name, " holds ", count, " values of ", element_size,
                                   " bytes, more than the ", end - p, " bytes left in the parameter section"));
    }
    const uint8_t* values = data_ + p;
    if (parameter->type == -1) {
      const int length = num_dims == 0 ? 1 : parameter->dims[0];
      const int64_t strings = length == 0 ? 0 : count / length;
      for (int64_t i = 0; i < strings; ++i) {
        parameter->strings.push_back(
            TrimBlanks(absl::string_view(reinterpret_cast<const char*>(values + i * length), length)));
      }
    } else {
      parameter->numbers.reserve(count);
      for (int64_t i = 0; i < count; ++i) {
        const uint8_t* v = values + i * element_size;
        switch (parameter->type) {
          case 1: parameter->numbers.push_back(v[0]); break;
          case 2: parameter->numbers.push_back(decoder_->Int16(v)); break;
          default: parameter->numbers.push_back(decoder_->Float(v)); break;
        }
      }
    }
    return absl::OkStatus();
  }

  const C3dParameter* Find(absl::string_view group, absl::string_view name) const {
    return file_.FindParameter(group, name);
  }

  // A numeric parameter's first value, if it exists and has one.
  std::optional<double> Number(absl::string_view group, absl::string_view name) const {
    const C3dParameter* p = Find(group, name);
    if (p == nullptr || p->numbers.empty()) return std::nullopt;
    return p->numbers[0];
  }

  // Character parameters GROUP:NAME, NAME2, NAME3, ... concatenated.
  std::vector<std::string> Strings(absl::string_view group, absl::string_view name) const {
    std::vector<std::string> out;
    for (int n = 1;; ++n) {
      const C3dParameter* p = Find(group, n == 1 ? std::string(name) : absl::StrCat(name, n));
      if (p == nullptr) break;
      out.insert(out.end(), p->strings.begin(), p->strings.end());
    }
    return out;
  }

  absl::Status ParseHeaderAndPointParameters() {
    num_points_ = decoder_->Uint16(data_ + 2);
    file_.analog_values_per_frame = decoder_->Uint16(data_ + 4);
    int64_t first = decoder_->Uint16(data_ + 6);
    int64_t last = decoder_->Uint16(data_ + 8);
    // TRIAL:ACTUAL_*_FIELD hold frame numbers beyond 65535 as two 16-bit words.
    const C3dParameter* start_field = Find("TRIAL", "ACTUAL_START_FIELD");
    const C3dParameter* end_field = Find("TRIAL", "ACTUAL_END_FIELD");
    if (start_field && end_field && start_field->numbers.size() >= 2 && end_field->numbers.size() >= 2) {
      auto word = [](double v) { return UnsignedWord(v).value_or(0); };
      const int64_t trial_first = word(start_field->numbers[0]) + (word(start_field->numbers[1]) << 16);
      const int64_t trial_last = word(end_field->numbers[0]) + (word(end_field->numbers[1]) << 16);
      // The header's 16-bit words saturate at 65535; only then do the TRIAL words decide.
      if (last == 65535 || last < first) {
        first = trial_first;
        last = trial_last;
      } else if (trial_first != first || trial_last != last) {
        file_.warnings.push_back(absl::StrCat("TRIAL:ACTUAL_START/END_FIELD say frames ", trial_first, "..",
                                              trial_last, ", the header ", first, "..", last, "; using the header"));
      }
    }
    if (const auto long_frames = Number("POINT", "LONG_FRAMES");
        last == 65535 && long_frames && *long_frames >= 1 && *long_frames <= 1e12) {
      last = first + static_cast<int64_t>(*long_frames) - 1;  // Qualisys' way past 65535
    }
    if (first < 1 || last < first) {
      return Error(6, absl::StrCat("frame range ", first, "..", last, " is empty or starts before frame 1"));
    }
    file_.first_frame = first;
    expected_frames_ = last - first + 1;
    if (expected_frames_ > options_.max_frames) {
      return absl::ResourceExhaustedError(absl::StrCat(source_, ": ", expected_frames_,
                                                       " frames, over the limit of ", options_.max_frames));
    }
    if (num_points_ > options_.max_points) {
      return absl::ResourceExhaustedError(absl::StrCat(source_, ": ", num_points_, " points, over the limit of ",
                                                       options_.max_points));
    }
    if (const auto used = Number("POINT", "USED"); used && UnsignedWord(*used) != num_points_) {
      file_.warnings.push_back(absl::StrCat("POINT:USED says ", *used, " points, the header ", num_points_,
                                            "; using the header"));
    }

    double scale = Number("POINT", "SCALE").value_or(HeaderFloat(7));
    if (!std::isfinite(scale) || scale == 0) {
      return ParameterError("POINT", "SCALE", absl::StrCat("is ", scale, "; must be a finite non-zero number"));
    }
    file_.point_scale = scale;
    const double rate = Number("POINT", "RATE").value_or(HeaderFloat(11));
    if (!std::isfinite(rate) || rate <= 0) {
      return ParameterError("POINT", "RATE", absl::StrCat("is ", rate, "; must be a positive frame rate"));
    }
    file_.point_rate = rate;
    if (const C3dParameter* units = Find("POINT", "UNITS"); units && !units->strings.empty()) {
      file_.point_units = units->strings[0];
    }

    std::vector<std::string> labels = Strings("POINT", "LABELS");
    if (static_cast<int64_t>(labels.size()) < num_points_) {
      return ParameterError("POINT", "LABELS", absl::StrCat("(with LABELS2, ...) names ", labels.size(),
                                                            " points, fewer than the ", num_points_, " stored"));
    }
    labels.resize(num_points_);
    file_.point_labels = std::move(labels);

    int64_t data_block = decoder_->Uint16(data_ + 16);
    if (const auto start = Number("POINT", "DATA_START"); start && data_block == 0) {
      data_block = UnsignedWord(*start).value_or(0);
    }
    data_start_ = (data_block - 1) * kBlock;
    if (data_block < 2 || data_start_ <= parameter_start_) {
      return Error(16, absl::StrCat("data section block ", data_block, " does not lie after the parameter section (block ",
                                    parameter_start_ / kBlock + 1, ")"));
    }
    return absl::OkStatus();
  }

  // EVENT:TIMES holds each event's (minutes, seconds) or seconds. Real files
  // store it as the specification's 2 x N array, as N x 2 (all minutes, then
  // all seconds), or with one dimension: 2 N values in pairs, or N seconds.
  absl::Status ParseEvents() {
    const C3dParameter* times = Find("EVENT", "TIMES");
    if (times == nullptr) return ParseHeaderEvents();
    const std::vector<std::string> labels = Strings("EVENT", "LABELS");
    const std::vector<std::string> contexts = Strings("EVENT", "CONTEXTS");
    const int64_t values = static_cast<int64_t>(times->numbers.size());
    std::optional<int64_t> used;
    if (const auto u = Number("EVENT", "USED")) used = UnsignedWord(*u);
    // The number of events the other parameters speak of, for a 1-D TIMES.
    const int64_t named = used.value_or(static_cast<int64_t>(std::max(labels.size(), contexts.size())));
    enum class Layout { kPairs, kMinutesThenSeconds, kSeconds };
    Layout layout;
    int64_t count;
    const std::vector<int>& d = times->dims;
    if (d.size() == 2 && d[0] == 2) {
      layout = Layout::kPairs, count = d[1];
    } else if (d.size() == 2 && d[1] == 2) {
      layout = Layout::kMinutesThenSeconds, count = d[0];
    } else if (d.size() <= 1 && named > 0 && values == 2 * named) {
      layout = Layout::kPairs, count = named;
    } else if (d.size() <= 1 && (values == named || named == 0)) {
      layout = Layout::kSeconds, count = values;
    } else if (d.size() <= 1 && values % 2 == 0 && values / 2 >= named) {
      layout = Layout::kPairs, count = values / 2;
    } else {
      return ParameterError("EVENT", "TIMES", absl::StrCat(
          "has dimensions [", absl::StrJoin(d, ", "), "] and ", values, " values for ", named,
          " events: neither 2 x N nor N x 2 (minutes, seconds) nor N seconds"));
    }
    if (used) count = std::min(count, *used);
    const C3dParameter* icons = Find("EVENT", "ICON_IDS");
    const C3dParameter* flags = Find("EVENT", "GENERIC_FLAGS");
    auto int_at = [](const C3dParameter* p, int64_t i) {
      if (p == nullptr || i >= static_cast<int64_t>(p->numbers.size())) return 0;
      return static_cast<int>(std::clamp(p->numbers[i], -32768.0, 65535.0));
    };
    const int64_t rows = layout == Layout::kMinutesThenSeconds ? d[0] : 0;
    for (int64_t i = 0; i < count; ++i) {
      C3dEvent event;
      switch (layout) {
        case Layout::kPairs: event.time_s = times->numbers[2 * i] * 60.0 + times->numbers[2 * i + 1]; break;
        case Layout::kMinutesThenSeconds: event.time_s = times->numbers[i] * 60.0 + times->numbers[rows + i]; break;
        case Layout::kSeconds: event.time_s = times->numbers[i]; break;
      }
      // Over 100 days is no capture time; bounding it keeps every time writable as float.
      if (!(std::abs(event.time_s) <= kMaxEventSeconds)) {
        return ParameterError("EVENT", "TIMES", absl::StrCat("event ", i + 1, " is at ", event.time_s,
                                                             " s, not a capture time (within ±1e7 s)"));
      }
      if (i < static_cast<int64_t>(labels.size())) event.label = labels[i];
      if (i < static_cast<int64_t>(contexts.size())) event.context = contexts[i];
      event.icon_id = int_at(icons, i);
      event.generic_flag = int_at(flags, i);
      file_.events.push_back(std::move(event));
    }
    return absl::OkStatus();
  }

  // Which points are model outputs: the labels listed by POINT:ANGLES,
  // FORCES, MOMENTS, POWERS, SCALARS, REACTIONS and by every parameter that
  // POINT:TYPE_GROUPS names (in pairs: parameter, singular), except
  // MODELED_MARKERS, whose points are positions.
  void ClassifyPoints() {
    std::vector<std::string> groups = {"ANGLES", "FORCES", "MOMENTS", "POWERS", "SCALARS", "REACTIONS"};
    const std::vector<std::string> type_groups = Strings("POINT", "TYPE_GROUPS");
    for (size_t i = 0; i < type_groups.size(); i += 2) {
      const std::string g = absl::AsciiStrToUpper(type_groups[i]);
      if (g.empty() || g == "MODELED_MARKERS" || g == "LABELS" || g == "DESCRIPTIONS" || g == "UNITS") continue;
      if (std::find(groups.begin(), groups.end(), g) == groups.end()) groups.push_back(g);
    }
    file_.point_outputs.assign(file_.point_labels.size(), "");
    for (const std::string& g : groups) {
      const std::vector<std::string> listed = Strings("POINT", g);
      for (size_t j = 0; j < file_.point_labels.size(); ++j) {
        if (!file_.point_outputs[j].empty() || file_.point_labels[j].empty()) continue;
        if (std::find(listed.begin(), listed.end(), file_.point_labels[j]) != listed.end()) file_.point_outputs[j] = g;
      }
    }
  }

  // Without an EVENT group, up to 18 events with 4-character labels may sit
  // in header words 153..234.
  absl::Status ParseHeaderEvents() {
    const int count = std::clamp<int>(HeaderInt16(151), 0, 18);
    for (int i = 0; i < count; ++i) {
      C3dEvent event;
      event.time_s = HeaderFloat(153 + 2 * i);
      event.label = TrimBlanks(absl::string_view(reinterpret_cast<const char*>(data_) + 2 * 198 + 4 * i, 4));
      if (std::abs(event.time_s) <= kMaxEventSeconds) file_.events.push_back(std::move(event));
    }
    return absl::OkStatus();
  }

  absl::Status ParsePointData() {
    const bool is_float = file_.point_scale < 0;
    const int64_t value_size = is_float ? 4 : 2;
    const int64_t frame_bytes = (4 * num_points_ + file_.analog_values_per_frame) * value_size;
    if (frame_bytes == 0) {
      return Error(2, "frames hold no points and no analog samples");
    }
    const int64_t available = std::max<int64_t>(0, size_ - data_start_);
    const int64_t present = available / frame_bytes;
    int64_t frames = expected_frames_;
    if (present < expected_frames_) {
      if (!options_.allow_truncated || present == 0) {
        return absl::InvalidArgumentError(absl::StrCat(
            source_, ": truncated: the header promises ", expected_frames_, " frames (", file_.first_frame, "..",
            file_.first_frame + expected_frames_ - 1, ") but the data section holds ", present,
            present == 0 ? "" : " (the allow_truncated option, e.g. dtfcn inspect --allow_truncated, reads them)"));
      }
      file_.warnings.push_back(absl::StrCat("truncated: read ", present, " of the ", expected_frames_,
                                            " frames the header promises"));
      frames = present;
    }
    if (frames * num_points_ * 3 > options_.max_values) {
      return absl::ResourceExhaustedError(absl::StrCat(source_, ": ", frames, " frames x ", num_points_,
                                                       " points, over the limit of ", options_.max_values, " values"));
    }
    file_.num_frames = frames;
    file_.points.resize(frames * num_points_ * 3);
    const float scale = static_cast<float>(std::abs(file_.point_scale));
    const float nan = std::numeric_limits<float>::quiet_NaN();
    for (int64_t t = 0; t < frames; ++t) {
      const uint8_t* frame = data_ + data_start_ + t * frame_bytes;
      float* out = file_.points.data() + t * num_points_ * 3;  // no points: an empty vector, no element to index
      for (int64_t j = 0; j < num_points_; ++j, out += 3) {
        const uint8_t* v = frame + j * 4 * value_size;
        bool missing;
        if (is_float) {
          const float residual = decoder_->Float(v + 12);
          for (int a = 0; a < 3; ++a) out[a] = decoder_->Float(v + 4 * a);
          missing = !(residual >= 0) || !std::isfinite(out[0]) || !std::isfinite(out[1]) || !std::isfinite(out[2]);
        } else {
          for (int a = 0; a < 3; ++a) out[a] = decoder_->Int16(v + 2 * a) * scale;
          missing = decoder_->Int16(v + 6) < 0;
        }
        if (missing) out[0] = out[1] = out[2] = nan;
      }
    }
    return absl::OkStatus();
  }

  const uint8_t* data_;
  int64_t size_;
  std::string source_;
  C3dReadOptions options_;
  std::optional<Decoder> decoder_;
  C3dFile file_;
  int64_t parameter_start_ = 0;
  int64_t data_start_ = 0;
  int64_t num_points_ = 0;
  int64_t expected_frames_ = 0;
};

// Appends one parameter record; `last` ends the section (offset 0).
void AppendParameter(const Encoder& enc, int group_id, absl::string_view name, int type,
                     const std::vector<int>& dims, absl::string_view payload, std::string* out) {
  out->push_back(static_cast<char>(name.size()));
  out->push_back(static_cast<char>(group_id));
  out->append(name.data(), name.size());
  const size_t record_rest = 2 + 1 + 1 + dims.size() + payload.size() + 1;
  enc.Int16(static_cast<int16_t>(record_rest), out);
  out->push_back(static_cast<char>(type));
  out->push_back(static_cast<char>(dims.size()));
  for (int d : dims) out->push_back(static_cast<char>(d));
  out->append(payload.data(), payload.size());
  out->push_back(0);  // no description
}

void AppendGroup(const Encoder& enc, int id, absl::string_view name, std::string* out) {
  out->push_back(static_cast<char>(name.size()));
  out->push_back(static_cast<char>(-id));
  out->append(name.data(), name.size());
  enc.Int16(2 + 1, out);
  out->push_back(0);
}

// Character array payload: `strings` padded to a common width.
std::pair<std::vector<int>, std::string> CharArray(const std::vector<std::string>& strings, int min_width) {
  int width = min_width;
  for (const std::string& s : strings) width = std::max<int>(width, static_cast<int>(s.size()));
  std::string payload;
  for (const std::string& s : strings) {
    payload.append(s);
    payload.append(width - s.size(), ' ');
  }
  return {{width, static_cast<int>(strings.size())}, payload};
}

}  // namespace

const C3dParameter* C3dFile::FindParameter(absl::string_view group, absl::string_view name) const {
  for (const C3dParameter& p : parameters) {
    if (absl::EqualsIgnoreCase(p.group, group) && absl::EqualsIgnoreCase(p.name, name)) return &p;
  }
  return nullptr;
}

absl::StatusOr<C3dFile> ParseC3d(absl::string_view bytes, absl::string_view source,
                                 const C3dReadOptions& options) {
  return Parser(bytes, source, options).Parse();
}

absl::StatusOr<C3dFile> ReadC3dFile(const std::string& path, const C3dReadOptions& options) {
  ASSIGN_OR_RETURN(std::string bytes, ReadFile(path));
  return ParseC3d(bytes, path, options);
}

std::string WriteC3d(const C3dFile& file, C3dProcessor processor) {
  const Encoder enc(processor);
  const int points = file.num_points();
  // Parameter section, blocks counted once it is complete.
  std::string params(4, '\0');
  params[3] = static_cast<char>(processor);
  auto int16s = [&](std::initializer_list<int> values) {
    std::string s;
    for (int v : values) enc.Int16(static_cast<int16_t>(v), &s);
    return s;
  };
  auto float1 = [&](float v) {
    std::string s;
    enc.Float(v, &s);
    return s;
  };
  const int64_t last_frame = file.first_frame + file.num_frames - 1;
  AppendGroup(enc, 1, "POINT", &params);
  AppendParameter(enc, 1, "USED", 2, {}, int16s({points}), &params);
  // Integer storage when the file's scale is positive: coordinates in units of it.
  const bool as_int = file.point_scale > 0;
  const float scale = as_int ? static_cast<float>(file.point_scale) : -1.0f;
  AppendParameter(enc, 1, "SCALE", 4, {}, float1(scale), &params);
  AppendParameter(enc, 1, "RATE", 4, {}, float1(static_cast<float>(file.point_rate)), &params);
  AppendParameter(enc, 1, "FRAMES", 2, {}, int16s({static_cast<int>(std::min<int64_t>(file.num_frames, 65535))}),
                  &params);
  // Labels in chunks of 255 (one dimension byte): LABELS, LABELS2, ...
  for (int chunk = 0; chunk * 255 < std::max(points, 1); ++chunk) {
    std::vector<std::string> part(file.point_labels.begin() + chunk * 255,
                                  file.point_labels.begin() + std::min(points, (chunk + 1) * 255));
    auto [dims, payload] = CharArray(part, 1);
    AppendParameter(enc, 1, chunk == 0 ? "LABELS" : absl::StrCat("LABELS", chunk + 1), -1, dims, payload, &params);
  }
  {
    auto [dims, payload] = CharArray({file.point_units}, 1);
    AppendParameter(enc, 1, "UNITS", -1, {dims[0]}, payload, &params);
  }
  const size_t data_start_at = params.size();  // DATA_START record, patched below
  AppendParameter(enc, 1, "DATA_START", 2, {}, int16s({0}), &params);
  AppendGroup(enc, 2, "TRIAL", &params);
  AppendParameter(enc, 2, "ACTUAL_START_FIELD", 2, {2},
                  int16s({static_cast<int>(file.first_frame & 0xffff), static_cast<int>(file.first_frame >> 16)}),
                  &params);
  AppendParameter(enc, 2, "ACTUAL_END_FIELD", 2, {2},
                  int16s({static_cast<int>(last_frame & 0xffff), static_cast<int>(last_frame >> 16)}), &params);
  if (!file.events.empty()) {
    std::vector<std::string> labels, contexts;
    std::string times;
    for (const C3dEvent& e : file.events) {
      labels.push_back(e.label);
      contexts.push_back(e.context);
      const double minutes = std::floor(e.time_s / 60.0);
      enc.Float(static_cast<float>(minutes), &times);
      enc.Float(static_cast<float>(e.time_s - minutes * 60.0), &times);
    }
    AppendGroup(enc, 3, "EVENT", &params);
    AppendParameter(enc, 3, "USED", 2, {}, int16s({static_cast<int>(file.events.size())}), &params);
    auto [ldims, lpayload] = CharArray(labels, 1);
    AppendParameter(enc, 3, "LABELS", -1, ldims, lpayload, &params);
    auto [cdims, cpayload] = CharArray(contexts, 1);
    AppendParameter(enc, 3, "CONTEXTS", -1, cdims, cpayload, &params);
    AppendParameter(enc, 3, "TIMES", 4, {2, static_cast<int>(file.events.size())}, times, &params);
  }
  params.append(2, '\0');  // a zero name length ends the parameters
  const int64_t param_blocks = (static_cast<int64_t>(params.size()) + kBlock - 1) / kBlock;
  params.resize(param_blocks * kBlock, '\0');
  params[2] = static_cast<char>(param_blocks);
  const int data_block = static_cast<int>(2 + param_blocks);
  {
    // Patch DATA_START's value: after name length, id, "DATA_START", offset, type, dims.
    std::string v;
    enc.Int16(static_cast<int16_t>(data_block), &v);
    const size_t value_at = data_start_at + 2 + 10 + 2 + 2;
    params.replace(value_at, 2, v);
  }

  std::string header;
  header.push_back(2);
  header.push_back(static_cast<char>(kHeaderKey));
  enc.Int16(static_cast<int16_t>(points), &header);
  enc.Int16(0, &header);  // no analog
  enc.Int16(static_cast<int16_t>(std::min<int64_t>(file.first_frame, 65535)), &header);
  enc.Int16(static_cast<int16_t>(std::min<int64_t>(last_frame, 65535)), &header);
  enc.Int16(0, &header);  // max interpolation gap
  enc.Float(scale, &header);
  enc.Int16(static_cast<int16_t>(data_block), &header);
  enc.Int16(0, &header);  // analog samples per frame
  enc.Float(static_cast<float>(file.point_rate), &header);
  header.resize(kBlock, '\0');

  std::string out = header + params;
  out.reserve(out.size() + file.points.size() / 3 * 16);
  for (int64_t t = 0; t < file.num_frames; ++t) {
    for (int j = 0; j < points; ++j) {
      const float* p = &file.points[(t * points + j) * 3];
      const bool missing = std::isnan(p[0]);
      if (as_int) {
        for (int a = 0; a < 3; ++a) {
          const float v = missing ? 0.0f : std::clamp(std::round(p[a] / scale), -32768.0f, 32767.0f);
          enc.Int16(static_cast<int16_t>(v), &out);
        }
        enc.Int16(missing ? -1 : 0, &out);
      } else {
        for (int a = 0; a < 3; ++a) enc.Float(missing ? 0.0f : p[a], &out);
        enc.Float(missing ? -1.0f : 0.0f, &out);
      }
    }
  }
  return out;
}

absl::StatusOr<Motion> C3dToMotion(const C3dFile& file, absl::string_view source,
                                   const C3dMotionOptions& options) {
  const int points = file.num_points();
  const int64_t frames = file.num_frames;
  if (frames == 0) return absl::InvalidArgumentError(absl::StrCat(source, ": the C3D has no frames"));
  // Bounded before the cast: a rate may be any positive float.
  const int64_t max_gap =
      static_cast<int64_t>(std::floor(std::min(options.max_gap_seconds * file.point_rate, 1e15) + 1e-9));
  Motion motion;
  motion.frame_rate = file.point_rate;
  motion.num_frames = frames;
  std::vector<int> kept;
  std::vector<std::string> seen;
  for (int j = 0; j < points; ++j) {
    if (!file.is_marker(j)) continue;  // a model output (angle, force, ...), no position
    const std::string& label = file.point_labels[j];
    if (label.empty() || std::find(seen.begin(), seen.end(), label) != seen.end()) {
      motion.unusable_joints.push_back(absl::StrCat(label.empty() ? absl::StrCat("point ", j + 1) : label,
                                                    ": ", label.empty() ? "has no label" : "label repeated"));
      continue;
    }
    seen.push_back(label);
    bool any = false;
    for (int64_t t = 0; t < frames && !any; ++t) any = !std::isnan(file.at(t, j, 0));
    if (!any) {
      motion.unusable_joints.push_back(absl::StrCat(label, ": missing in every frame"));
      continue;
    }
    kept.push_back(j);
    motion.joint_names.push_back(label);
  }
  const int J = static_cast<int>(kept.size());
  motion.positions.resize(frames * J * 3);
  for (int k = 0; k < J; ++k) {
    const int j = kept[k];
    int64_t previous = -1;  // last present frame
    for (int64_t t = 0; t <= frames; ++t) {
      if (t < frames && std::isnan(file.at(t, j, 0))) continue;
      // Fill previous+1 .. t-1 from the present samples around the gap; a
      // long one is bridged the same way and listed as a gap.
      if (t - previous - 1 > max_gap) motion.gaps.push_back({k, previous + 1, t - previous - 1});
      for (int64_t g = previous + 1; g < t; ++g) {
        for (int a = 0; a < 3; ++a) {
          float v;
          if (previous < 0) v = file.at(t, j, a);
          else if (t >= frames) v = file.at(previous, j, a);
          else {
            const double w = double(g - previous) / double(t - previous);
            v = static_cast<float>((1 - w) * file.at(previous, j, a) + w * file.at(t, j, a));
          }
          motion.positions[(g * J + k) * 3 + a] = v;
        }
      }
      if (t < frames) {
        for (int a = 0; a < 3; ++a) motion.positions[(t * J + k) * 3 + a] = file.at(t, j, a);
      }
      previous = t;
    }
  }
  if (J == 0) {
    return absl::InvalidArgumentError(absl::StrCat(source, ": no marker is usable (",
                                                   motion.unusable_joints.empty() ? "no marker points" :
                                                   motion.unusable_joints.front(), ")"));
  }
  if (absl::Status s = ValidateMotion(motion); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(source, ": ", s.message()));
  }
  return motion;
}

}  // namespace dtfcn

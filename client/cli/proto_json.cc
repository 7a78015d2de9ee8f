#include "client/cli/proto_json.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <map>
#include <utility>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "google/protobuf/descriptor.h"

namespace dtfcn::cli {
namespace {

using google::protobuf::Descriptor;
using google::protobuf::FieldDescriptor;
using google::protobuf::Message;
using google::protobuf::Reflection;

// A singular field printed as null when unset: a message, or a proto3 `optional` scalar.
bool IsNullable(const FieldDescriptor* f) {
  return !f->is_repeated() && (f->cpp_type() == FieldDescriptor::CPPTYPE_MESSAGE || f->has_optional_keyword());
}

// Length of the valid UTF-8 sequence that starts at s[i] (not ASCII), or 0.
size_t Utf8SequenceLength(absl::string_view s, size_t i) {
  const auto c = static_cast<unsigned char>(s[i]);
  size_t n;
  uint32_t code, least;
  if ((c & 0xE0) == 0xC0) {
    n = 2, code = c & 0x1F, least = 0x80;
  } else if ((c & 0xF0) == 0xE0) {
    n = 3, code = c & 0x0F, least = 0x800;
  } else if ((c & 0xF8) == 0xF0) {
    n = 4, code = c & 0x07, least = 0x10000;
  } else {
    return 0;
  }
  if (i + n > s.size()) return 0;
  for (size_t k = 1; k < n; ++k) {
    const auto d = static_cast<unsigned char>(s[i + k]);
    if ((d & 0xC0) != 0x80) return 0;
    code = (code << 6) | (d & 0x3F);
  }
  if (code < least || code > 0x10FFFF || (code >= 0xD800 && code <= 0xDFFF)) return 0;
  return n;
}

// A JSON string literal of `s`; bytes that are not UTF-8 (a file name in
// another encoding) become U+FFFD, so that the line stays valid JSON.
void AppendString(absl::string_view s, std::string* out) {
  out->push_back('"');
  for (size_t i = 0; i < s.size();) {
    const auto c = static_cast<unsigned char>(s[i]);
    if (c >= 0x80) {
      const size_t n = Utf8SequenceLength(s, i);
      if (n == 0) {
        out->append("\\ufffd");
        ++i;
      } else {
        out->append(s.data() + i, n);
        i += n;
      }
      continue;
    }
    if (c == '"' || c == '\\') {
      out->push_back('\\');
      out->push_back(static_cast<char>(c));
    } else if (c == '\n') {
      out->append("\\n");
    } else if (c == '\t') {
      out->append("\\t");
    } else if (c < 0x20) {
      absl::StrAppendFormat(out, "\\u%04x", c);
    } else {
      out->push_back(static_cast<char>(c));
    }
    ++i;
  }
  out->push_back('"');
}

template <typename T>
void AppendFloating(T value, std::string* out) {
  if (!std::isfinite(value)) {
    out->append("null");
    return;
  }
  char buffer[64];
  const std::to_chars_result r = std::to_chars(buffer, buffer + sizeof buffer, value);  // shortest round trip
  out->append(buffer, r.ptr);
}

void AppendMessage(const Message& m, std::string* out);

// Field f of m: the singular value (index < 0) or element `index` of a repeated field.
void AppendValue(const Message& m, const FieldDescriptor* f, int index, std::string* out) {
  const Reflection* r = m.GetReflection();
  const bool repeated = index >= 0;
  switch (f->cpp_type()) {
    case FieldDescriptor::CPPTYPE_INT32:
      absl::StrAppend(out, repeated ? r->GetRepeatedInt32(m, f, index) : r->GetInt32(m, f));
      break;
    case FieldDescriptor::CPPTYPE_INT64:
      absl::StrAppend(out, repeated ? r->GetRepeatedInt64(m, f, index) : r->GetInt64(m, f));
      break;
    case FieldDescriptor::CPPTYPE_UINT32:
      absl::StrAppend(out, repeated ? r->GetRepeatedUInt32(m, f, index) : r->GetUInt32(m, f));
      break;
    case FieldDescriptor::CPPTYPE_UINT64:
      absl::StrAppend(out, repeated ? r->GetRepeatedUInt64(m, f, index) : r->GetUInt64(m, f));
      break;
    case FieldDescriptor::CPPTYPE_DOUBLE:
      AppendFloating(repeated ? r->GetRepeatedDouble(m, f, index) : r->GetDouble(m, f), out);
      break;
    case FieldDescriptor::CPPTYPE_FLOAT:
      AppendFloating(repeated ? r->GetRepeatedFloat(m, f, index) : r->GetFloat(m, f), out);
      break;
    case FieldDescriptor::CPPTYPE_BOOL:
      out->append((repeated ? r->GetRepeatedBool(m, f, index) : r->GetBool(m, f)) ? "true" : "false");
      break;
    case FieldDescriptor::CPPTYPE_ENUM: {
      const int number = repeated ? r->GetRepeatedEnumValue(m, f, index) : r->GetEnumValue(m, f);
      if (const auto* value = f->enum_type()->FindValueByNumber(number)) {
        AppendString(value->name(), out);
      } else {
        absl::StrAppend(out, number);  // a value newer than this build
      }
      break;
    }
    case FieldDescriptor::CPPTYPE_STRING: {
      std::string scratch;
      const std::string& s =
          repeated ? r->GetRepeatedStringReference(m, f, index, &scratch) : r->GetStringReference(m, f, &scratch);
      AppendString(f->type() == FieldDescriptor::TYPE_BYTES ? absl::Base64Escape(s) : s, out);
      break;
    }
    case FieldDescriptor::CPPTYPE_MESSAGE:
      AppendMessage(repeated ? r->GetRepeatedMessage(m, f, index) : r->GetMessage(m, f), out);
      break;
  }
}

void AppendMap(const Message& m, const FieldDescriptor* f, std::string* out) {
  const Reflection* r = m.GetReflection();
  const FieldDescriptor* key = f->message_type()->map_key();
  const FieldDescriptor* value = f->message_type()->map_value();
  std::map<std::string, std::string> entries;  // JSON key → JSON value, sorted
  for (int i = 0; i < r->FieldSize(m, f); ++i) {
    const Message& entry = r->GetRepeatedMessage(m, f, i);
    std::string k, v;
    AppendValue(entry, key, -1, &k);
    if (k.front() != '"') k = absl::StrCat("\"", k, "\"");  // integer and bool keys
    AppendValue(entry, value, -1, &v);
    entries[k] = std::move(v);
  }
  out->push_back('{');
  out->append(absl::StrJoin(entries, ",", absl::PairFormatter(":")));
  out->push_back('}');
}

void AppendMessage(const Message& m, std::string* out) {
  const Descriptor* d = m.GetDescriptor();
  const Reflection* r = m.GetReflection();
  out->push_back('{');
  bool first = true;
  for (int i = 0; i < d->field_count(); ++i) {
    const FieldDescriptor* f = d->field(i);
    if (f->real_containing_oneof() != nullptr && !r->HasField(m, f)) continue;
    if (!first) out->push_back(',');
    first = false;
    AppendString(f->name(), out);
    out->push_back(':');
    if (f->is_map()) {
      AppendMap(m, f, out);
    } else if (f->is_repeated()) {
      out->push_back('[');
      for (int k = 0; k < r->FieldSize(m, f); ++k) {
        if (k > 0) out->push_back(',');
        AppendValue(m, f, k, out);
      }
      out->push_back(']');
    } else if (IsNullable(f) && !r->HasField(m, f)) {
      out->append("null");
    } else {
      AppendValue(m, f, -1, out);
    }
  }
  out->push_back('}');
}

std::string Quoted(absl::string_view s) {
  std::string out;
  AppendString(s, &out);
  return out;
}

// The "$defs" of every message reachable from the records, by full name.
class SchemaDefs {
 public:
  static std::string Ref(const Descriptor* d) { return absl::StrCat("{\"$ref\":\"#/$defs/", d->full_name(), "\"}"); }

  void Add(const Descriptor* d) {
    if (defs_.contains(d->full_name())) return;
    defs_[d->full_name()];  // claimed before the fields: a message may contain itself
    std::vector<std::string> properties, required;
    for (int i = 0; i < d->field_count(); ++i) {
      const FieldDescriptor* f = d->field(i);
      properties.push_back(absl::StrCat(Quoted(f->name()), ":", FieldSchema(f)));
      if (f->real_containing_oneof() == nullptr) required.push_back(Quoted(f->name()));
    }
    defs_[d->full_name()] = absl::StrCat("{\"type\":\"object\",\"additionalProperties\":false,\"required\":[",
                                         absl::StrJoin(required, ","), "],\"properties\":{",
                                         absl::StrJoin(properties, ","), "}}");
  }
  const std::map<std::string, std::string>& defs() const { return defs_; }

 private:
  std::string FieldSchema(const FieldDescriptor* f) {
    if (f->is_map()) {
      return absl::StrCat("{\"type\":\"object\",\"additionalProperties\":", ValueSchema(f->message_type()->map_value()),
                          "}");
    }
    const std::string value = ValueSchema(f);
    if (f->is_repeated()) return absl::StrCat("{\"type\":\"array\",\"items\":", value, "}");
    if (IsNullable(f)) return absl::StrCat("{\"anyOf\":[", value, ",{\"type\":\"null\"}]}");
    return value;
  }

  std::string ValueSchema(const FieldDescriptor* f) {
    switch (f->cpp_type()) {
      case FieldDescriptor::CPPTYPE_INT32:
      case FieldDescriptor::CPPTYPE_INT64:
        return "{\"type\":\"integer\"}";
      case FieldDescriptor::CPPTYPE_UINT32:
      case FieldDescriptor::CPPTYPE_UINT64:
        return "{\"type\":\"integer\",\"minimum\":0}";
      case FieldDescriptor::CPPTYPE_DOUBLE:
      case FieldDescriptor::CPPTYPE_FLOAT:
        return "{\"type\":[\"number\",\"null\"]}";
      case FieldDescriptor::CPPTYPE_BOOL:
        return "{\"type\":\"boolean\"}";
      case FieldDescriptor::CPPTYPE_ENUM: {
        std::vector<std::string> names;
        for (int i = 0; i < f->enum_type()->value_count(); ++i) names.push_back(Quoted(f->enum_type()->value(i)->name()));
        return absl::StrCat("{\"enum\":[", absl::StrJoin(names, ","), "]}");
      }
      case FieldDescriptor::CPPTYPE_STRING:
        return f->type() == FieldDescriptor::TYPE_BYTES ? "{\"type\":\"string\",\"contentEncoding\":\"base64\"}"
                                                        : "{\"type\":\"string\"}";
      case FieldDescriptor::CPPTYPE_MESSAGE:
        Add(f->message_type());
        return Ref(f->message_type());
    }
    return "{}";
  }

  std::map<std::string, std::string> defs_;
};

// Compact JSON indented by two spaces per level. An array of scalars, and
// a short object of scalars and such arrays, stay on one line.
std::string Indented(absl::string_view json) {
  // One past the end of the string literal that starts at json[i].
  auto string_end = [&](size_t i) {
    for (++i; json[i] != '"'; ++i) {
      if (json[i] == '\\') ++i;
    }
    return i + 1;
  };
  // One past the bracket that closes the one at json[i], and whether an object opens inside.
  auto container_end = [&](size_t i, bool* holds_object) {
    int depth = 0;
    *holds_object = false;
    for (;; ++i) {
      if (json[i] == '"') i = string_end(i) - 1;
      if (json[i] == '{' || json[i] == '[') {
        *holds_object = *holds_object || (depth > 0 && json[i] == '{');
        ++depth;
      }
      if ((json[i] == '}' || json[i] == ']') && --depth == 0) return i + 1;
    }
  };
  std::string out;
  int depth = 0;
  auto newline = [&] { absl::StrAppend(&out, "\n", std::string(2 * depth, ' ')); };
  for (size_t i = 0; i < json.size(); ++i) {
    const char c = json[i];
    if (c == '"') {
      const size_t end = string_end(i);
      out.append(json.data() + i, end - i);
      i = end - 1;
      continue;
    }
    if (c == '{' || c == '[') {
      bool holds_object;
      const size_t end = container_end(i, &holds_object);
      const bool nested = absl::string_view(json.data() + i + 1, end - i - 2).find('[') != absl::string_view::npos;
      if (!holds_object && (c == '[' ? !nested : end - i <= 100)) {
        for (size_t k = i; k < end; ++k) {  // on one line, with a space after ',' and ':'
          if (json[k] == '"') {
            const size_t e = string_end(k);
            out.append(json.data() + k, e - k);
            k = e - 1;
          } else {
            out.push_back(json[k]);
            if (json[k] == ',' || json[k] == ':') out.push_back(' ');
          }
        }
        i = end - 1;
        continue;
      }
      out.push_back(c);
      ++depth;
      newline();
    } else if (c == '}' || c == ']') {
      --depth;
      newline();
      out.push_back(c);
    } else if (c == ',') {
      out.push_back(',');
      newline();
    } else if (c == ':') {
      out.append(": ");
    } else {
      out.push_back(c);
    }
  }
  out.push_back('\n');
  return out;
}

}  // namespace

std::string ToJson(const google::protobuf::Message& message) {
  std::string out;
  AppendMessage(message, &out);
  return out;
}

std::string JsonSchemaOf(const std::string& title, const std::string& description,
                         const std::vector<JsonRecord>& records) {
  SchemaDefs defs;
  std::vector<std::string> one_of, record_defs;
  for (const JsonRecord& r : records) {
    defs.Add(r.type);
    one_of.push_back(absl::StrCat("{\"$ref\":\"#/$defs/", r.name, "\"}"));
    record_defs.push_back(absl::StrCat(Quoted(r.name), ":{\"description\":", Quoted(r.description),
                                       ",\"$ref\":\"#/$defs/", r.type->full_name(), "\"}"));
  }
  for (const auto& [name, schema] : defs.defs()) record_defs.push_back(absl::StrCat(Quoted(name), ":", schema));
  return Indented(absl::StrCat("{\"$schema\":\"https://json-schema.org/draft/2020-12/schema\",\"title\":", Quoted(title),
                               ",\"description\":", Quoted(description), ",\"oneOf\":[", absl::StrJoin(one_of, ","),
                               "],\"$defs\":{", absl::StrJoin(record_defs, ","), "}}"));
}

}  // namespace dtfcn::cli

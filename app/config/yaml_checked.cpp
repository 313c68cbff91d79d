#include "config/yaml_checked.hpp"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>
#include <system_error>
#include <utility>

namespace tdvdc::config {

namespace {

// yaml-cpp tags: "?" for a plain (unquoted, untagged) scalar, "!" for a quoted one.
constexpr const char* kPlainTag = "?";
constexpr std::size_t kMaxWrittenChars = 120;

std::string quoted(std::string_view s) {
  std::string out;
  out.reserve(s.size() + 2);
  out += '\'';
  out += s;
  out += '\'';
  return out;
}

std::string joinNames(const std::vector<std::string>& names) {
  if (names.empty()) return "(none)";
  std::string out;
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (i != 0) out += ", ";
    out += names[i];
  }
  return out;
}

const char* typeName(const YAML::Node& node) {
  switch (node.Type()) {
    case YAML::NodeType::Undefined:
      return "nothing";
    case YAML::NodeType::Null:
      return "an empty value";
    case YAML::NodeType::Scalar:
      return "a scalar";
    case YAML::NodeType::Sequence:
      return "a sequence";
    case YAML::NodeType::Map:
      return "a map";
  }
  return "an unknown node";
}

// "got <value as written>" or "got <value as written> (<why>)".
std::string got(const YAML::Node& node, std::string_view why = {}) {
  std::string out = "got " + writtenValue(node);
  if (!why.empty()) {
    out += " (";
    out += why;
    out += ')';
  }
  return out;
}

// "got <value> (<its kind>)" for a node of the wrong kind; an empty value is "got nothing (an
// empty value)".
std::string gotWrongKind(const YAML::Node& node) {
  if (!node.IsDefined() || node.IsNull()) return "got nothing (an empty value)";
  return got(node, typeName(node));
}

bool isPlainScalar(const YAML::Node& node) {
  return node.IsScalar() && node.Tag() == kPlainTag;
}

// The key of a map entry as a string, refusing non-scalar keys.
std::string keyText(const YamlField& map, const YAML::Node& key) {
  if (!key.IsScalar()) {
    fail(YamlField{map.ctx, key, map.mark()}, got(key, "a map key must be a plain name"),
         "plain scalar keys");
  }
  return key.Scalar();
}

// Edit distance (insertions, deletions, substitutions, and swaps of two neighbours) between two
// short keys, for the "did you mean" of an unknown key.
std::size_t editDistance(std::string_view a, std::string_view b) {
  std::vector<std::vector<std::size_t>> d(a.size() + 1, std::vector<std::size_t>(b.size() + 1, 0));
  for (std::size_t i = 0; i <= a.size(); ++i) d[i][0] = i;
  for (std::size_t j = 0; j <= b.size(); ++j) d[0][j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t sub = d[i - 1][j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1);
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, sub});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1]) d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
    }
  }
  return d[a.size()][b.size()];
}

// " (did you mean 'period_s'?)" when one allowed key is close to `key` (a typo: at most a third of
// its letters, at least one, differ), else empty.
std::string suggestion(std::string_view key, const std::vector<std::string>& allowed) {
  const std::size_t limit = std::max<std::size_t>(1, key.size() / 3);
  std::string best;
  std::size_t best_d = limit + 1;
  for (const std::string& a : allowed) {
    const std::size_t dist = editDistance(key, a);
    if (dist < best_d) {
      best_d = dist;
      best = a;
    }
  }
  return best.empty() ? std::string{} : " (did you mean " + quoted(best) + "?)";
}

void requireKeysImpl(const YamlField& map, const std::vector<std::string>& allowed) {
  requireMap(map);
  std::vector<std::pair<std::string, YAML::Mark>> seen;
  for (auto it = map.node.begin(); it != map.node.end(); ++it) {
    const std::string k = keyText(map, it->first);
    const YamlField key_field{map.ctx.key(k), it->first, it->first.Mark()};
    bool known = false;
    for (const std::string& a : allowed) known = known || (a == k);
    if (!known) {
      fail(key_field, "unknown key " + quoted(k) + suggestion(k, allowed), "the keys " + joinNames(allowed));
    }
    for (const auto& [name, mark] : seen) {
      if (name == k) {
        const std::string first_line =
            mark.is_null() ? std::string{} : " (first written on line " +
                                                 std::to_string(mark.line + 1) + ")";
        fail(key_field, "duplicate key " + quoted(k) + first_line, "each key at most once");
      }
    }
    seen.emplace_back(k, it->first.Mark());
  }
}

// Parses the text of a plain scalar as a YAML 1.2 core-schema number. Returns the problem, or an
// empty string on success.
std::string parseNumber(const std::string& text, double& out) {
  std::string_view s = text;
  if (s.empty()) return "not a number";
  // The YAML special floats, reported as such so the author sees why.
  std::string_view unsigned_part = s;
  if (unsigned_part.front() == '+' || unsigned_part.front() == '-') unsigned_part.remove_prefix(1);
  if (unsigned_part == ".nan" || unsigned_part == ".NaN" || unsigned_part == ".NAN" ||
      unsigned_part == "nan" || unsigned_part == "NaN" || unsigned_part == "NAN") {
    return "NaN is not a finite number";
  }
  if (unsigned_part == ".inf" || unsigned_part == ".Inf" || unsigned_part == ".INF" ||
      unsigned_part == "inf" || unsigned_part == "Inf" || unsigned_part == "INF" ||
      unsigned_part == "infinity" || unsigned_part == "Infinity") {
    return "infinity is not a finite number";
  }
  // Core-schema syntax: [-+]? ( \.[0-9]+ | [0-9]+ ( \.[0-9]* )? ) ( [eE] [-+]? [0-9]+ )?
  std::size_t i = 0;
  if (s[i] == '+' || s[i] == '-') ++i;
  std::size_t int_digits = 0;
  while (i < s.size() && s[i] >= '0' && s[i] <= '9') {
    ++i;
    ++int_digits;
  }
  std::size_t frac_digits = 0;
  if (i < s.size() && s[i] == '.') {
    ++i;
    while (i < s.size() && s[i] >= '0' && s[i] <= '9') {
      ++i;
      ++frac_digits;
    }
  }
  if (int_digits == 0 && frac_digits == 0) return "not a number";
  if (i < s.size() && (s[i] == 'e' || s[i] == 'E')) {
    ++i;
    if (i < s.size() && (s[i] == '+' || s[i] == '-')) ++i;
    std::size_t exp_digits = 0;
    while (i < s.size() && s[i] >= '0' && s[i] <= '9') {
      ++i;
      ++exp_digits;
    }
    if (exp_digits == 0) return "not a number";
  }
  if (i != s.size()) return "not a number";

  // std::from_chars does not take a leading '+'.
  if (s.front() == '+') s.remove_prefix(1);
  double v = 0.0;
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec == std::errc::result_out_of_range) return "magnitude out of the range of a double";
  if (ec != std::errc{} || ptr != s.data() + s.size()) return "not a number";
  if (!std::isfinite(v)) return "not a finite number";
  out = v;
  return {};
}

YAML::Node parseSingleDocument(const std::string& text, const std::string& source_name) {
  std::vector<YAML::Node> docs;
  try {
    docs = YAML::LoadAll(text);
  } catch (const YAML::Exception& e) {
    std::string loc = source_name;
    if (!e.mark.is_null()) {
      loc += ':' + std::to_string(e.mark.line + 1) + ':' + std::to_string(e.mark.column + 1);
    }
    throw ConfigError(loc + ": malformed YAML: " + e.msg);
  }
  if (docs.size() > 1) {
    throw ConfigError(source_name + ": holds " + std::to_string(docs.size()) +
                      " YAML documents; allowed: exactly one document");
  }
  return docs.empty() ? YAML::Node(YAML::NodeType::Null) : docs.front();
}

}  // namespace

// ---- YamlContext ------------------------------------------------------------------------------

YamlContext::YamlContext(std::string source_name) : source_(std::move(source_name)) {}

YamlContext::YamlContext(std::string source, std::string path)
    : source_(std::move(source)), path_(std::move(path)) {}

YamlContext YamlContext::key(std::string_view name) const {
  std::string p = path_;
  if (!p.empty()) p += '.';
  p += name;
  return YamlContext(source_, std::move(p));
}

YamlContext YamlContext::index(std::size_t i) const {
  return YamlContext(source_, path_ + '[' + std::to_string(i) + ']');
}

std::string YamlContext::displayPath() const {
  return path_.empty() ? std::string("(document root)") : path_;
}

std::string YamlContext::message(const YAML::Mark& mark, std::string_view problem,
                                 std::string_view allowed) const {
  std::string out = source_;
  if (!mark.is_null()) {
    out += ':' + std::to_string(mark.line + 1) + ':' + std::to_string(mark.column + 1);
  }
  out += ": ";
  out += displayPath();
  out += ": ";
  out += problem;
  if (!allowed.empty()) {
    out += "; allowed: ";
    out += allowed;
  }
  return out;
}

YAML::Mark YamlField::mark() const {
  if (node.IsDefined() && !node.IsNull()) {
    const YAML::Mark m = node.Mark();
    if (!m.is_null()) return m;
  }
  return key_mark;
}

// ---- NumberRange ------------------------------------------------------------------------------

NumberRange NumberRange::finite() { return NumberRange{}; }
NumberRange NumberRange::positive() { return greaterThan(0.0); }
NumberRange NumberRange::nonNegative() { return atLeast(0.0); }
NumberRange NumberRange::atLeast(double lo) { return NumberRange{lo, std::nullopt, false, false}; }
NumberRange NumberRange::greaterThan(double lo) {
  return NumberRange{lo, std::nullopt, true, false};
}
NumberRange NumberRange::closed(double lo, double hi) { return NumberRange{lo, hi, false, false}; }

bool NumberRange::contains(double v) const {
  if (!std::isfinite(v)) return false;
  if (lo && (lo_open ? !(v > *lo) : !(v >= *lo))) return false;
  if (hi && (hi_open ? !(v < *hi) : !(v <= *hi))) return false;
  return true;
}

std::string NumberRange::describe() const {
  if (!lo && !hi) return "any finite number";
  if (lo && hi) {
    return std::string("a finite number in ") + (lo_open ? "(" : "[") + formatNumber(*lo) + ", " +
           formatNumber(*hi) + (hi_open ? ")" : "]");
  }
  if (lo) return std::string("a finite number ") + (lo_open ? "> " : ">= ") + formatNumber(*lo);
  return std::string("a finite number ") + (hi_open ? "< " : "<= ") + formatNumber(*hi);
}

std::string formatNumber(double v) {
  char buf[64];
  const auto [ptr, ec] = std::to_chars(buf, buf + sizeof buf, v);
  if (ec != std::errc{}) return "?";
  return std::string(buf, ptr);
}

// ---- documents --------------------------------------------------------------------------------

ConfigFileText readConfigFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    const int err = errno;
    throw ConfigError(path + ": cannot open file" +
                      (err != 0 ? std::string(": ") + std::strerror(err) : std::string{}));
  }
  std::ostringstream buf;
  buf << in.rdbuf();
  if (in.bad()) throw ConfigError(path + ": read error");
  // The parent directory, as std::filesystem::path::parent_path() has it.
  const std::size_t slash = path.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "." : slash == 0 ? "/" : path.substr(0, slash);
  return ConfigFileText{buf.str(), dir};
}

YamlField loadYamlFile(const std::string& path) { return parseYamlText(readConfigFile(path).text, path); }

YamlField parseYamlText(const std::string& text, const std::string& source_name) {
  return YamlField{YamlContext(source_name), parseSingleDocument(text, source_name),
                   YAML::Mark::null_mark()};
}

// ---- structure --------------------------------------------------------------------------------

void fail(const YamlField& field, std::string_view problem, std::string_view allowed) {
  throw ConfigError(field.ctx.message(field.mark(), problem, allowed));
}

std::string writtenValue(const YAML::Node& node) {
  if (!node.IsDefined()) return "nothing";
  if (node.IsNull()) return "nothing (empty value)";
  if (node.IsScalar()) {
    if (node.Tag() == "!") return '"' + node.Scalar() + '"';
    std::string s = quoted(node.Scalar());
    if (node.Tag() != kPlainTag) s = node.Tag() + ' ' + s;
    return s;
  }
  YAML::Emitter e;
  e.SetSeqFormat(YAML::Flow);
  e.SetMapFormat(YAML::Flow);
  e << node;
  std::string s = e.good() ? std::string(e.c_str()) : std::string(typeName(node));
  if (s.size() > kMaxWrittenChars) s = s.substr(0, kMaxWrittenChars) + " ...";
  return quoted(s);
}

void requireMap(const YamlField& field) {
  if (!field.node.IsMap()) {
    fail(field, gotWrongKind(field.node), "a map");
  }
}

void requireKeys(const YamlField& map, std::initializer_list<std::string_view> allowed) {
  std::vector<std::string> names;
  names.reserve(allowed.size());
  for (std::string_view a : allowed) names.emplace_back(a);
  requireKeysImpl(map, names);
}

void requireKeys(const YamlField& map, const std::vector<std::string>& allowed) {
  requireKeysImpl(map, allowed);
}

std::optional<YamlField> optionalKey(const YamlField& map, std::string_view key) {
  requireMap(map);
  std::optional<YamlField> found;
  for (auto it = map.node.begin(); it != map.node.end(); ++it) {
    if (!it->first.IsScalar() || it->first.Scalar() != key) continue;
    const YamlField f{map.ctx.key(key), it->second, it->first.Mark()};
    if (found) {
      fail(YamlField{f.ctx, it->first, it->first.Mark()},
           "duplicate key " + quoted(key) +
               (found->key_mark.is_null()
                    ? std::string{}
                    : " (first written on line " + std::to_string(found->key_mark.line + 1) + ")"),
           "each key at most once");
    }
    found = f;
  }
  return found;
}

YamlField requireKey(const YamlField& map, std::string_view key) {
  std::optional<YamlField> f = optionalKey(map, key);
  if (!f) {
    std::vector<std::string> present;
    for (auto it = map.node.begin(); it != map.node.end(); ++it) {
      if (it->first.IsScalar()) present.push_back(it->first.Scalar());
    }
    fail(map, "missing required key " + quoted(key) + " (keys present: " + joinNames(present) + ")",
         "a map that contains " + quoted(key));
  }
  return *f;
}

std::size_t requireSequence(const YamlField& field) {
  if (!field.node.IsSequence()) {
    fail(field, gotWrongKind(field.node),
         "a sequence");
  }
  return field.node.size();
}

void requireSequence(const YamlField& field, std::size_t n) {
  const std::string allowed = "a sequence of exactly " + std::to_string(n) + " entries";
  if (!field.node.IsSequence()) {
    fail(field, gotWrongKind(field.node),
         allowed);
  }
  if (field.node.size() != n) {
    fail(field,
         got(field.node, "a sequence of " + std::to_string(field.node.size()) + " entries"),
         allowed);
  }
}

YamlField element(const YamlField& seq, std::size_t i) {
  return YamlField{seq.ctx.index(i), seq.node[i], seq.mark()};
}

// ---- values -----------------------------------------------------------------------------------

double readDouble(const YamlField& field, const NumberRange& range) {
  const std::string allowed = range.describe();
  if (!field.node.IsScalar()) {
    fail(field, gotWrongKind(field.node),
         allowed);
  }
  if (!isPlainScalar(field.node)) {
    fail(field, got(field.node, "a quoted or tagged scalar, expected a plain number"), allowed);
  }
  double v = 0.0;
  const std::string problem = parseNumber(field.node.Scalar(), v);
  if (!problem.empty()) fail(field, got(field.node, problem), allowed);
  if (!range.contains(v)) fail(field, got(field.node, "out of range"), allowed);
  return v;
}

bool readBool(const YamlField& field) {
  constexpr std::string_view allowed = "true or false";
  if (isPlainScalar(field.node)) {
    const std::string& s = field.node.Scalar();
    if (s == "true" || s == "True" || s == "TRUE") return true;
    if (s == "false" || s == "False" || s == "FALSE") return false;
  }
  fail(field, got(field.node, "not a boolean"), allowed);
}

std::string readString(const YamlField& field, bool allow_empty) {
  const char* allowed = allow_empty ? "a string" : "a non-empty string";
  if (!field.node.IsScalar()) {
    fail(field, gotWrongKind(field.node),
         allowed);
  }
  if (!allow_empty && field.node.Scalar().empty()) {
    fail(field, got(field.node, "an empty string"), allowed);
  }
  return field.node.Scalar();
}

std::vector<double> readDoubleList(const YamlField& field, std::size_t n,
                                   const NumberRange& range) {
  requireSequence(field, n);
  std::vector<double> out;
  out.reserve(n);
  for (std::size_t i = 0; i < n; ++i) out.push_back(readDouble(element(field, i), range));
  return out;
}

Eigen::Vector3d readVector3(const YamlField& field, const NumberRange& range) {
  const std::vector<double> v = readDoubleList(field, 3, range);
  return Eigen::Vector3d(v[0], v[1], v[2]);
}

Eigen::Matrix3d readMatrix3(const YamlField& field, const NumberRange& range) {
  requireSequence(field, 3);
  Eigen::Matrix3d m;
  for (std::size_t r = 0; r < 3; ++r) {
    const std::vector<double> row = readDoubleList(element(field, r), 3, range);
    for (std::size_t c = 0; c < 3; ++c) {
      m(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(c)) = row[c];
    }
  }
  return m;
}

std::string readChoice(const YamlField& f, std::initializer_list<std::string_view> allowed) {
  const std::string v = readString(f);
  std::string list;
  for (std::string_view a : allowed) {
    if (v == a) return v;
    if (!list.empty()) list += ", ";
    list += a;
  }
  fail(f, "got " + writtenValue(f.node), "one of " + list);
}

int readInt(const YamlField& f, int lo, int hi) {
  const double v = readDouble(f, NumberRange::closed(lo, hi));
  if (v != std::floor(v)) fail(f, "got " + writtenValue(f.node) + " (not an integer)", NumberRange::closed(lo, hi).describe());
  return static_cast<int>(v);
}

}  // namespace tdvdc::config

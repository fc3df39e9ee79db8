// The strict YAML binder: loading with the duplicate-key check, scalar conversion (exact
// integers, finite in-range numbers), mapping and sequence binding with key-path errors.
#include "binder/binder.h"

#include <charconv>
#include <cmath>
#include <map>

#include "core/base/input_file.h"

namespace mct::bind {
namespace {

std::string Number(double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v);
  return std::string(buf, r.ptr);
}

std::string Quoted(const YAML::Node& n) { return "'" + n.Scalar() + "'"; }

// YAML's spellings of infinity and NaN (1.1 and 1.2 core schema) and the C ones from_chars takes.
bool IsNonFiniteWord(std::string s) {
  if (!s.empty() && (s[0] == '+' || s[0] == '-')) s.erase(0, 1);
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s == ".inf" || s == ".nan" || s == "inf" || s == "nan" || s == "infinity";
}

}  // namespace

bool Range::Contains(double v) const {
  if (lo_open ? !(v > lo) : !(v >= lo)) return false;
  if (hi_open ? !(v < hi) : !(v <= hi)) return false;
  return true;
}

std::string Range::Describe() const {
  const bool has_lo = std::isfinite(lo), has_hi = std::isfinite(hi);
  if (has_lo && !has_hi) return (lo_open ? "> " : ">= ") + Number(lo);
  if (!has_lo && has_hi) return (hi_open ? "< " : "<= ") + Number(hi);
  return std::string("in ") + (lo_open ? "(" : "[") + Number(lo) + ", " + Number(hi) +
         (hi_open ? ")" : "]");
}

Result<Binder> Binder::Load(const std::string& path) {
  auto text = ReadInputFile(path, kMaxConfigFileBytes);
  if (!text.ok()) return text.error();
  return Parse(path, *text);
}

Result<Binder> Binder::Parse(const std::string& path, const std::string& text) {
  Binder b;
  b.path_ = path;
  try {
    b.root_ = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    return MakeError(path + ":" + std::to_string(e.mark.line + 1) +
                     ": YAML syntax error: " + e.msg);
  }
  size_t count = 0;
  if (auto st = b.CheckTree(b.root_, "", 0, &count); !st.ok()) return st.error();
  return b;
}

// Duplicate keys, non-scalar keys, depth and size, over the whole document.
Status Binder::CheckTree(const YAML::Node& n, const std::string& key, int depth,
                         size_t* count) const {
  if (++*count > kMaxNodes)
    return Fail(n, key, "more than " + std::to_string(kMaxNodes) + " nodes (aliases?)");
  if (depth > kMaxDepth)
    return Fail(n, key, "nested deeper than " + std::to_string(kMaxDepth) + " levels");
  if (n.IsSequence()) {
    for (size_t i = 0; i < n.size(); ++i)
      if (auto st = CheckTree(n[i], Index(key, i), depth + 1, count); !st.ok()) return st;
  } else if (n.IsMap()) {
    std::map<std::string, int> first_line;
    for (const auto& kv : n) {
      if (!kv.first.IsScalar()) return Fail(kv.first, key, "keys must be plain names");
      const std::string k = Join(key, kv.first.Scalar());
      const auto [it, fresh] = first_line.emplace(kv.first.Scalar(), kv.first.Mark().line + 1);
      if (!fresh)
        return Fail(kv.first, k,
                    "duplicate key (first on line " + std::to_string(it->second) + ")");
      if (auto st = CheckTree(kv.second, k, depth + 1, count); !st.ok()) return st;
    }
  }
  return OkStatus();
}

Error Binder::Fail(const YAML::Node& at, const std::string& key, const std::string& what) const {
  std::string m = path_;
  if (at.IsDefined() && !at.Mark().is_null()) {
    m += ':';
    m += std::to_string(at.Mark().line + 1);
  }
  m += ": ";
  if (!key.empty()) m += key + ": ";
  return MakeError(m + what);
}

Error Binder::FailPath(const std::string& why) const {
  const size_t colon = why.find(": ");
  const std::string key = why.substr(0, colon);
  YAML::Node n = root_;
  size_t i = 0;
  while (i < key.size()) {
    const size_t end = key.find_first_of(".[", i + 1);
    std::string tok = key.substr(i, end == std::string::npos ? std::string::npos : end - i);
    i = end == std::string::npos ? key.size() : end;
    if (!tok.empty() && tok[0] == '.') tok.erase(0, 1);
    if (tok.empty()) break;
    const YAML::Node& cur = n;
    YAML::Node next;
    if (tok[0] == '[') {
      size_t k = 0;
      std::from_chars(tok.data() + 1, tok.data() + tok.size(), k);
      if (cur.IsSequence() && k < cur.size()) next.reset(cur[k]);
      i += 1;  // ']'
    } else if (cur.IsMap() && cur[tok]) {
      next.reset(cur[tok]);
    }
    if (!next.IsDefined()) break;
    n.reset(next);
  }
  return Fail(n, key, colon == std::string::npos ? "invalid" : why.substr(colon + 2));
}

Status Binder::Map(const YAML::Node& n, const std::string& key, const std::vector<Field>& fields,
                   const std::string& context) const {
  if (!n.IsMap()) return Fail(n, key, "must be a mapping");
  for (const auto& kv : n) {
    const std::string k = kv.first.Scalar();
    bool known = false;
    for (const Field& f : fields) known = known || f.key == k;
    if (!known) {
      std::string all;
      for (const Field& f : fields) all += (all.empty() ? "" : ", ") + f.key;
      return Fail(kv.first, Join(key, k), "unknown key" + context + " (allowed: " + all + ")");
    }
  }
  for (const Field& f : fields) {
    const YAML::Node v = n[f.key];
    if (!v) {
      if (f.required) return Fail(n, Join(key, f.key), "missing");
      continue;
    }
    if (auto st = f.bind(v, Join(key, f.key)); !st.ok()) return st;
  }
  return OkStatus();
}

Status Binder::List(
    const YAML::Node& n, const std::string& key, size_t min_size,
    const std::function<Status(const YAML::Node&, const std::string&, size_t)>& each) const {
  if (!n.IsSequence() || n.size() < min_size)
    return Fail(n, key, min_size > 0 ? "must be a non-empty list" : "must be a list");
  for (size_t i = 0; i < n.size(); ++i)
    if (auto st = each(n[i], Index(key, i), i); !st.ok()) return st;
  return OkStatus();
}

Status Binder::Numbers(const YAML::Node& n, const std::string& key, size_t lo, size_t hi,
                       std::vector<double>* out) const {
  const std::string count =
      lo == hi ? std::to_string(lo) : std::to_string(lo) + "-" + std::to_string(hi);
  if (!n.IsSequence() || n.size() < lo || n.size() > hi)
    return Fail(n, key, "expected " + count + " numbers");
  out->assign(n.size(), 0.0);
  for (size_t i = 0; i < n.size(); ++i)
    if (auto st = GetNumber(n[i], Index(key, i), &(*out)[i]); !st.ok()) return st;
  return OkStatus();
}

Status Binder::GetNumber(const YAML::Node& n, const std::string& key, double* v, Range r,
                         const char* unit) const {
  const std::string u = unit ? std::string(" (") + unit + ")" : "";
  if (!n.IsScalar()) return Fail(n, key, "must be a number" + u);
  std::string_view s = n.Scalar();
  if (IsNonFiniteWord(std::string(s))) return Fail(n, key, Quoted(n) + " is not a finite number");
  if (!s.empty() && s[0] == '+') s.remove_prefix(1);
  double x = 0.0;
  const auto res = std::from_chars(s.data(), s.data() + s.size(), x);
  if (res.ec == std::errc::result_out_of_range)
    return Fail(n, key, Quoted(n) + " is out of the range of a double");
  if (res.ec != std::errc() || res.ptr != s.data() + s.size() || s.empty())
    return Fail(n, key, Quoted(n) + " is not a number" + u);
  if (!std::isfinite(x)) return Fail(n, key, Quoted(n) + " is not a finite number");
  if (!r.Contains(x)) return Fail(n, key, "must be " + r.Describe() + u);
  *v = x;
  return OkStatus();
}

Status Binder::GetInteger(const YAML::Node& n, const std::string& key, int64_t* v, int64_t lo,
                          int64_t hi, const char* what) const {
  const std::string range =
      hi == std::numeric_limits<int64_t>::max()
          ? (lo == std::numeric_limits<int64_t>::min() ? "" : " >= " + std::to_string(lo))
          : " in " + std::to_string(lo) + ".." + std::to_string(hi);
  const std::string want = what ? std::string("must be ") + what : "must be an integer";
  if (!n.IsScalar()) return Fail(n, key, want);
  std::string_view s = n.Scalar();
  if (!s.empty() && s[0] == '+') s.remove_prefix(1);
  int64_t x = 0;
  const auto res = std::from_chars(s.data(), s.data() + s.size(), x);
  if (res.ec == std::errc::result_out_of_range)
    return Fail(n, key, Quoted(n) + " is out of range (" + want.substr(8) + range + ")");
  if (res.ec != std::errc() || res.ptr != s.data() + s.size() || s.empty())
    return Fail(n, key, want + ", not " + Quoted(n));
  if (x < lo || x > hi) {
    if (what) return Fail(n, key, want + range);
    return Fail(n, key, "must be" + range);
  }
  *v = x;
  return OkStatus();
}

Status Binder::GetBool(const YAML::Node& n, const std::string& key, bool* v) const {
  bool b = false;
  if (!n.IsScalar() || !YAML::convert<bool>::decode(n, b))
    return Fail(n, key, "must be true or false");
  *v = b;
  return OkStatus();
}

Status Binder::GetString(const YAML::Node& n, const std::string& key, std::string* v) const {
  if (!n.IsScalar()) return Fail(n, key, "must be a string");
  *v = n.Scalar();
  return OkStatus();
}

Field Binder::Number(const char* key, double* v, Range r, const char* unit) const {
  return {key, [=, this](const YAML::Node& n, const std::string& k) {
            return GetNumber(n, k, v, r, unit);
          }};
}

Field Binder::Number(const char* key, std::optional<double>* v, Range r, const char* unit) const {
  return {key, [=, this](const YAML::Node& n, const std::string& k) -> Status {
            double x = 0.0;
            if (auto st = GetNumber(n, k, &x, r, unit); !st.ok()) return st;
            *v = x;
            return OkStatus();
          }};
}

Field Binder::Scaled(const char* key, int64_t* v, double per_unit, Range r,
                     const char* unit) const {
  // Beyond ~292 years of ns an int64 overflows: refuse rather than wrap.
  const double limit = 9.2e18 / per_unit;
  Range capped = r;
  if (!(capped.hi < limit)) capped.hi = limit;
  return {key, [=, this](const YAML::Node& n, const std::string& k) -> Status {
            double x = 0.0;
            if (auto st = GetNumber(n, k, &x, capped, unit); !st.ok()) return st;
            *v = static_cast<int64_t>(std::llround(x * per_unit));
            return OkStatus();
          }};
}

Field Binder::Boolean(const char* key, bool* v) const {
  return {key, [=, this](const YAML::Node& n, const std::string& k) { return GetBool(n, k, v); }};
}

Field Binder::String(const char* key, std::string* v) const {
  return {key, [=, this](const YAML::Node& n, const std::string& k) { return GetString(n, k, v); }};
}

}  // namespace mct::bind

// Strict YAML binding for every configuration-like file (daemon config, calibration.yaml, scene
// files, the lcm section `mctrack listen` reads): a table of key -> field with type, range and
// unit. Unknown and duplicate keys, wrong types, out-of-range, overflowing and non-finite numbers
// are refused with one line "FILE:LINE: KEY: what", KEY the full path (cameras[1].params.fps).
// Depends only on core/base and yaml-cpp, so both config/ and capture/sim can use it.
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "core/base/result.h"

namespace mct::bind {

// An interval of allowed numbers; each end open or closed, infinite ends are unbounded.
struct Range {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool lo_open = false, hi_open = false;
  static Range AtLeast(double lo) { return {lo, Range().hi, false, false}; }
  static Range Above(double lo) { return {lo, Range().hi, true, false}; }
  static Range Closed(double lo, double hi) { return {lo, hi, false, false}; }
  static Range Open(double lo, double hi) { return {lo, hi, true, true}; }
  static Range AboveUpTo(double lo, double hi) { return {lo, hi, true, false}; }  // (lo, hi]
  bool Contains(double v) const;
  std::string Describe() const;  // "> 0", ">= 0", "in (0, 0.5)", "in [0, 1]"
};

// Binds the YAML value at a key path (`key`) to its target; an Error names file, line and key.
using BindFn = std::function<Status(const YAML::Node& value, const std::string& key)>;

struct Field {
  std::string key;
  BindFn bind;
  bool required = false;
};

// One parsed file. Load() refuses duplicate keys anywhere in the document (yaml-cpp keeps the
// first silently) and documents nested deeper than kMaxDepth or larger than kMaxNodes (alias
// bombs). The field builders capture their target pointers: call Map() while they are alive.
class Binder {
 public:
  static constexpr int kMaxDepth = 64;
  static constexpr size_t kMaxNodes = 1'000'000;

  // The file through ReadInputFile (regular files only, kMaxConfigFileBytes).
  static Result<Binder> Load(const std::string& path);
  // `text` as if read from `path` (tests, in-memory documents).
  static Result<Binder> Parse(const std::string& path, const std::string& text);

  const std::string& path() const { return path_; }
  const YAML::Node& root() const { return root_; }
  // "FILE:LINE: KEY: what" (no ":LINE" for a node without a position, no "KEY: " if empty).
  Error Fail(const YAML::Node& at, const std::string& key, const std::string& what) const;
  // why = "key.path[i].x: what" from a Check() or validator: Fail() at the deepest node of that
  // path found in the document (its line), with the key as given.
  Error FailPath(const std::string& why) const;

  // Checks that n is a mapping whose keys are all in `fields` and the required ones present,
  // then binds each present field in table order. `context` follows "unknown key" (" for
  // backend 'v4l2'").
  Status Map(const YAML::Node& n, const std::string& key, const std::vector<Field>& fields,
             const std::string& context = "") const;
  // A sequence of at least min_size elements; each(element, "key[i]", i).
  Status List(
      const YAML::Node& n, const std::string& key, size_t min_size,
      const std::function<Status(const YAML::Node&, const std::string&, size_t)>& each) const;
  // A sequence of lo..hi finite numbers.
  Status Numbers(const YAML::Node& n, const std::string& key, size_t lo, size_t hi,
                 std::vector<double>* out) const;

  // Scalars. Numbers must be finite and within range; integers exact (no "2.5", no overflow).
  Status GetNumber(const YAML::Node& n, const std::string& key, double* v, Range r = {},
                   const char* unit = nullptr) const;
  Status GetInteger(const YAML::Node& n, const std::string& key, int64_t* v,
                    int64_t lo = std::numeric_limits<int64_t>::min(),
                    int64_t hi = std::numeric_limits<int64_t>::max(),
                    const char* what = nullptr) const;
  Status GetBool(const YAML::Node& n, const std::string& key, bool* v) const;
  Status GetString(const YAML::Node& n, const std::string& key, std::string* v) const;

  // Field builders. `unit` is shown in messages ("must be > 0 (ms)"); `what` names an integer
  // ("a CPU number" -> "must be a CPU number in 0..4095").
  Field Number(const char* key, double* v, Range r = {}, const char* unit = nullptr) const;
  Field Number(const char* key, std::optional<double>* v, Range r = {},
               const char* unit = nullptr) const;
  // A file value in `unit` stored as an integer count of a smaller unit: deadline_ms -> ns.
  Field Scaled(const char* key, int64_t* v, double per_unit, Range r, const char* unit) const;
  // Without hi: any value the type holds ("must be >= lo"; larger ones are out of range).
  template <typename Int>
  Field Integer(const char* key, Int* v, int64_t lo = std::numeric_limits<Int>::min(),
                int64_t hi = MaxOf<Int>(), const char* what = nullptr) const {
    return {key, [=, this](const YAML::Node& n, const std::string& k) -> Status {
              int64_t x = 0;
              const bool open = hi == MaxOf<Int>();
              auto st =
                  GetInteger(n, k, &x, lo, open ? std::numeric_limits<int64_t>::max() : hi, what);
              if (!st.ok()) return st;
              if (x > hi) return Fail(n, k, "'" + n.Scalar() + "' is out of range");
              *v = static_cast<Int>(x);
              return OkStatus();
            }};
  }
  template <typename Int>
  Field Integer(const char* key, std::optional<Int>* v, int64_t lo, int64_t hi,
                const char* what = nullptr) const {
    return {key, [=, this](const YAML::Node& n, const std::string& k) -> Status {
              int64_t x = 0;
              if (auto st = GetInteger(n, k, &x, lo, hi, what); !st.ok()) return st;
              *v = static_cast<Int>(x);
              return OkStatus();
            }};
  }
  Field Boolean(const char* key, bool* v) const;
  Field String(const char* key, std::string* v) const;
  // One of `names`, stored as the paired value; "unknown WHAT 'x' (a, b, c)".
  template <typename E>
  Field Choice(const char* key, E* v, std::vector<std::pair<std::string, E>> names,
               const char* what) const {
    return {key, [=, this](const YAML::Node& n, const std::string& k) -> Status {
              std::string s;
              if (auto st = GetString(n, k, &s); !st.ok()) return st;
              std::string all;
              for (const auto& [name, value] : names) {
                if (name == s) {
                  *v = value;
                  return OkStatus();
                }
                all += (all.empty() ? "" : ", ") + name;
              }
              return Fail(n, k, std::string("unknown ") + what + " '" + s + "' (" + all + ")");
            }};
  }
  // A nested value bound by fn(value, full key).
  Field Custom(const char* key, BindFn fn) const { return {key, std::move(fn)}; }
  static Field Required(Field f) {
    f.required = true;
    return f;
  }

  // "a.b" / "b" when a is empty.
  static std::string Join(const std::string& a, const std::string& b) {
    return a.empty() ? b : a + "." + b;
  }
  static std::string Index(const std::string& key, size_t i) {
    return key + "[" + std::to_string(i) + "]";
  }

 private:
  template <typename Int>
  static constexpr int64_t MaxOf() {
    return std::numeric_limits<Int>::max() > std::numeric_limits<int64_t>::max()
               ? std::numeric_limits<int64_t>::max()
               : static_cast<int64_t>(std::numeric_limits<Int>::max());
  }
  Status CheckTree(const YAML::Node& n, const std::string& key, int depth, size_t* count) const;
  std::string path_;
  YAML::Node root_;
};

}  // namespace mct::bind

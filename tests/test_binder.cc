// binder/binder.h: the strict YAML binder every config reader uses. Duplicate and unknown keys,
// wrong types, out-of-range, overflowing and non-finite numbers are refused with one line
// "FILE:LINE: KEY: what"; valid values land in their fields.
#include "binder/binder.h"

#include <gtest/gtest.h>

namespace mct::bind {
namespace {

struct Sample {
  double rate_hz = 30.0;
  int count = 2;
  bool on = false;
  std::string name = "x";
  int64_t deadline_ns = 0;
  std::optional<double> gain;
  enum class Mode { kA, kB } mode = Mode::kA;
  std::vector<double> xyz;
};

Status Bind(const std::string& text, Sample* s) {
  auto b = Binder::Parse("f.yaml", text);
  if (!b.ok()) return b.error();
  const Binder& d = *b;
  return d.Map(
      d.root(), "",
      {d.Number("rate_hz", &s->rate_hz, Range::Above(0), "Hz"),
       d.Integer("count", &s->count, 1, 10), d.Boolean("on", &s->on),
       Binder::Required(d.String("name", &s->name)),
       d.Scaled("deadline_ms", &s->deadline_ns, 1e6, Range::AtLeast(0), "ms"),
       d.Number("gain", &s->gain, Range::Closed(0, 1)),
       d.Choice("mode", &s->mode, {{"a", Sample::Mode::kA}, {"b", Sample::Mode::kB}}, "mode"),
       d.Custom("sub", [&](const YAML::Node& n, const std::string& key) {
         return d.Map(n, key, {d.Custom("xyz", [&](const YAML::Node& v, const std::string& k) {
                        return d.Numbers(v, k, 3, 3, &s->xyz);
                      })});
       })});
}

std::string Error(const std::string& text) {
  Sample s;
  auto st = Bind(text, &s);
  EXPECT_FALSE(st.ok()) << text;
  if (st.ok()) return "";
  EXPECT_EQ(st.error().message.find('\n'), std::string::npos);
  return st.error().message;
}

TEST(Binder, BindsEveryFieldKind) {
  Sample s;
  auto st = Bind(
      "name: cam\nrate_hz: 60\ncount: +3\non: yes\ndeadline_ms: 2.5\ngain: 0.5\nmode: b\n"
      "sub: {xyz: [1, -2e-3, 3.5]}\n",
      &s);
  ASSERT_TRUE(st.ok()) << st.error().message;
  EXPECT_EQ(s.name, "cam");
  EXPECT_EQ(s.rate_hz, 60.0);
  EXPECT_EQ(s.count, 3);
  EXPECT_TRUE(s.on);
  EXPECT_EQ(s.deadline_ns, 2'500'000);
  EXPECT_EQ(s.gain, std::optional<double>(0.5));
  EXPECT_EQ(s.mode, Sample::Mode::kB);
  EXPECT_EQ(s.xyz, (std::vector<double>{1, -2e-3, 3.5}));
  Sample d;  // absent keys keep the struct's defaults
  ASSERT_TRUE(Bind("name: y\n", &d).ok());
  EXPECT_EQ(d.rate_hz, 30.0);
  EXPECT_EQ(d.count, 2);
  EXPECT_FALSE(d.gain.has_value());
}

TEST(Binder, DuplicateKeysAreRefusedAtEveryLevel) {
  EXPECT_EQ(Error("name: a\ncount: 2\nname: b\n"),
            "f.yaml:3: name: duplicate key (first on line 1)");
  EXPECT_EQ(Error("name: a\nsub:\n  xyz: [1, 2, 3]\n  xyz: [4, 5, 6]\n"),
            "f.yaml:4: sub.xyz: duplicate key (first on line 3)");
  EXPECT_EQ(Error("name: a\nlist:\n  - {p: 1, q: 2}\n  - {p: 1, p: 2}\n"),
            "f.yaml:4: list[1].p: duplicate key (first on line 4)");
  // Anywhere in the document, also under keys the table does not know.
  EXPECT_NE(Error("name: a\nsub: {xyz: [1, 2, 3], xyz: [1, 2, 3]}\n").find("sub.xyz: duplicate"),
            std::string::npos);
}

TEST(Binder, UnknownAndMissingKeys) {
  EXPECT_EQ(Error("name: a\ncolour: red\n").rfind("f.yaml:2: colour: unknown key (allowed: ", 0),
            0u);
  EXPECT_EQ(Error("name: a\nsub: {xyz: [1, 2, 3], w: 1}\n").rfind("f.yaml:2: sub.w: unknown", 0),
            0u);
  EXPECT_EQ(Error("count: 2\n"), "f.yaml:1: name: missing");
  EXPECT_EQ(Error("- a\n- b\n"), "f.yaml:1: must be a mapping");
}

TEST(Binder, NumbersMustBeFiniteAndInRange) {
  for (const char* v : {"1e400", "-1e400", "1e-400"})
    EXPECT_EQ(Error(std::string("name: a\nrate_hz: ") + v + "\n"),
              std::string("f.yaml:2: rate_hz: '") + v + "' is out of the range of a double");
  for (const char* v : {".nan", ".NaN", ".inf", "-.inf", "+.Inf", "nan", "inf"})
    EXPECT_EQ(Error(std::string("name: a\nrate_hz: ") + v + "\n"),
              std::string("f.yaml:2: rate_hz: '") + v + "' is not a finite number");
  EXPECT_EQ(Error("name: a\nrate_hz: 0\n"), "f.yaml:2: rate_hz: must be > 0 (Hz)");
  EXPECT_EQ(Error("name: a\nrate_hz: fast\n"), "f.yaml:2: rate_hz: 'fast' is not a number (Hz)");
  EXPECT_EQ(Error("name: a\nrate_hz: [1]\n"), "f.yaml:2: rate_hz: must be a number (Hz)");
  EXPECT_EQ(Error("name: a\ngain: 1.5\n"), "f.yaml:2: gain: must be in [0, 1]");
  EXPECT_EQ(Error("name: a\ndeadline_ms: -1\n"),
            "f.yaml:2: deadline_ms: must be in [0, 9.2e+12] (ms)");
  EXPECT_NE(Error("name: a\ndeadline_ms: 1e300\n").find("deadline_ms: must be in [0, "),
            std::string::npos);  // would overflow int64 ns
  EXPECT_EQ(Error("name: a\nsub: {xyz: [1, 1e999, 3]}\n"),
            "f.yaml:2: sub.xyz[1]: '1e999' is out of the range of a double");
  EXPECT_EQ(Error("name: a\nsub: {xyz: [1, 2]}\n"), "f.yaml:2: sub.xyz: expected 3 numbers");
}

TEST(Binder, IntegersAreExactAndInRange) {
  EXPECT_EQ(Error("name: a\ncount: 2.5\n"), "f.yaml:2: count: must be an integer, not '2.5'");
  EXPECT_EQ(Error("name: a\ncount: 11\n"), "f.yaml:2: count: must be in 1..10");
  EXPECT_EQ(Error("name: a\ncount: 99999999999999999999\n"),
            "f.yaml:2: count: '99999999999999999999' is out of range (an integer in 1..10)");
  EXPECT_EQ(Error("name: a\ncount: 4294967297\n"), "f.yaml:2: count: must be in 1..10");
  EXPECT_EQ(Error("name: a\non: maybe\n"), "f.yaml:2: on: must be true or false");
  EXPECT_EQ(Error("name: [a]\n"), "f.yaml:1: name: must be a string");
  EXPECT_EQ(Error("name: a\nmode: c\n"), "f.yaml:2: mode: unknown mode 'c' (a, b)");
}

TEST(Binder, SyntaxDepthAndFiles) {
  EXPECT_EQ(Error("name: [a\n").rfind("f.yaml:", 0), 0u);
  EXPECT_NE(Error(std::string(100, '[') + std::string(100, ']')).find("nested deeper than"),
            std::string::npos);
  // Alias expansion ("billion laughs"): the duplicate-key walk visits each alias again, so the
  // node cap ends it instead of running for minutes.
  std::string bomb = "a: &a [x, x, x, x, x, x, x, x, x, x]\n";
  for (char c = 'b'; c <= 'h'; ++c)
    bomb += std::string(1, c) + ": &" + c + " [*" + char(c - 1) + ", *" + char(c - 1) + ", *" +
            char(c - 1) + ", *" + char(c - 1) + ", *" + char(c - 1) + ", *" + char(c - 1) + ", *" +
            char(c - 1) + ", *" + char(c - 1) + ", *" + char(c - 1) + ", *" + char(c - 1) + "]\n";
  EXPECT_NE(Error(bomb).find("nodes (aliases?)"), std::string::npos);
  auto dir = Binder::Load("/");
  ASSERT_FALSE(dir.ok());
  EXPECT_NE(dir.error().message.find("directory"), std::string::npos) << dir.error().message;
  EXPECT_FALSE(Binder::Load("/nonexistent/x.yaml").ok());
}

}  // namespace
}  // namespace mct::bind

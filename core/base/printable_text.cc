// UTF-8 validation and escaping for printing untrusted text (see printable_text.h).
#include "core/base/printable_text.h"

#include <cstdint>

namespace mct {
namespace {

// Length of the valid UTF-8 sequence at s[i] (1..4) and its code point, or 0 if invalid
// (overlong, surrogate, above U+10FFFF, truncated).
int Utf8Sequence(std::string_view s, size_t i, uint32_t* cp) {
  const auto b = [&](size_t k) { return static_cast<unsigned char>(s[k]); };
  const unsigned char c = b(i);
  int n = 0;
  uint32_t min = 0;
  if (c < 0x80) {
    *cp = c;
    return 1;
  } else if ((c & 0xE0) == 0xC0) {
    n = 2, *cp = c & 0x1F, min = 0x80;
  } else if ((c & 0xF0) == 0xE0) {
    n = 3, *cp = c & 0x0F, min = 0x800;
  } else if ((c & 0xF8) == 0xF0) {
    n = 4, *cp = c & 0x07, min = 0x10000;
  } else {
    return 0;
  }
  if (i + static_cast<size_t>(n) > s.size()) return 0;
  for (int k = 1; k < n; ++k) {
    if ((b(i + k) & 0xC0) != 0x80) return 0;
    *cp = (*cp << 6) | (b(i + k) & 0x3F);
  }
  if (*cp < min || *cp > 0x10FFFF || (*cp >= 0xD800 && *cp <= 0xDFFF)) return 0;
  return n;
}

bool Unsafe(uint32_t cp) {
  return cp < 0x20 || (cp >= 0x7F && cp <= 0x9F) || (cp >= 0x202A && cp <= 0x202E) ||
         (cp >= 0x2066 && cp <= 0x2069);
}

void Escape(unsigned char c, std::string* out) {
  static const char kHex[] = "0123456789abcdef";
  *out += "\\x";
  *out += kHex[c >> 4];
  *out += kHex[c & 15];
}

}  // namespace

std::string PrintableText(std::string_view text, std::string_view also_escape) {
  std::string out;
  out.reserve(text.size());
  for (size_t i = 0; i < text.size();) {
    uint32_t cp = 0;
    const int n = Utf8Sequence(text, i, &cp);
    if (n == 0) {
      Escape(static_cast<unsigned char>(text[i++]), &out);
      continue;
    }
    const bool escape = Unsafe(cp) || (n == 1 && also_escape.find(text[i]) != also_escape.npos);
    for (int k = 0; k < n; ++k, ++i) {
      if (escape)
        Escape(static_cast<unsigned char>(text[i]), &out);
      else
        out += text[i];
    }
  }
  return out;
}

}  // namespace mct

// The marker sheet's layout and its small parsers; rendering is in marker_sheet_render.cc.
#include "tools/marker_sheet.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <set>

#include "core/markers/dictionary.h"

namespace mct::tools {
namespace {

// Clearance between the quiet zone and the cut line, so that cutting on the line (or its width)
// never eats into the quiet zone.
constexpr double kCutClearance = 1.0 * kMm;
// Footer, bottom up: text line, gap, bar, ticks above it, gap to the grid.
constexpr double kFooterText = 3.5 * kMm;
constexpr double kBarHeight = 1.5 * kMm;
constexpr double kTickHeight = 1.5 * kMm;
constexpr double kFooterGap = 2.0 * kMm;

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

// Shortest decimal that reads back to the same double (the writers' rule, docs/formats.md).
std::string Number(double v) {
  char buf[32];
  for (int precision = 1; precision <= 17; ++precision) {
    std::snprintf(buf, sizeof buf, "%.*g", precision, v);
    if (std::strtod(buf, nullptr) == v) break;
  }
  return buf;
}

}  // namespace

bool MarkerSheetOptions::Check(std::string* why) const {
  auto fail = [&](const std::string& w) {
    if (why) *why = w;
    return false;
  };
  const std::string p = Lower(paper);
  if (p != "a4" && p != "letter") return fail("paper '" + paper + "': must be a4 or letter");
  if (ids.empty()) return fail("no marker ids");
  if (!(marker_size > 0.0 && marker_size <= 1.0))
    return fail("marker size " + Number(marker_size) + " m: must be > 0 and <= 1 m");
  if (!(margin >= 0.0 && margin <= 0.05))
    return fail("margin " + Number(margin) + " m: must be within 0..0.05 m");
  if (!(quiet_zone_modules >= 1.0 && quiet_zone_modules <= 10.0))
    return fail("quiet zone " + Number(quiet_zone_modules) +
                " modules: must be within 1..10 (the detector needs >= 1 module of white)");
  if (!(label_height >= 0.0 && label_height <= 0.02))
    return fail("label height " + Number(label_height) + " m: must be within 0..0.02 m");
  if (!(scale_bar_length > 0.0 && scale_bar_length <= 0.2))
    return fail("scale bar " + Number(scale_bar_length) + " m: must be > 0 and <= 0.2 m");
  return true;
}

Result<MarkerSheetLayout> LayoutMarkerSheet(const MarkerSheetOptions& o) {
  std::string why;
  if (!o.Check(&why)) return MakeError(why);
  const auto dict_id = DictionaryIdFromName(o.dictionary);
  if (!dict_id)
    return MakeError("unknown dictionary '" + o.dictionary +
                     "' (OpenCV's names, with or without DICT_: 4X4_50 .. 7X7_1000, "
                     "ARUCO_ORIGINAL, APRILTAG_16h5, APRILTAG_25h9, APRILTAG_36h10, "
                     "APRILTAG_36h11)");
  const auto dict = GetDictionary(*dict_id);
  const int count = dict->bytesList.rows;
  MarkerSheetLayout l;
  l.dictionary = "DICT_" + DictionaryName(*dict_id);
  l.bits = dict->markerSize;
  std::set<int> seen;
  for (int id : o.ids) {
    if (id < 0 || id >= count)
      return MakeError("id " + std::to_string(id) + " is not in " + l.dictionary + " (ids 0-" +
                       std::to_string(count - 1) + ")");
    if (!seen.insert(id).second) return MakeError("id " + std::to_string(id) + " given twice");
  }
  const bool a4 = Lower(o.paper) == "a4";
  l.page_width = a4 ? 210 * kMm : 215.9 * kMm;
  l.page_height = a4 ? 297 * kMm : 279.4 * kMm;
  l.module = o.marker_size / (l.bits + 2);
  const double quiet = o.quiet_zone_modules * l.module;
  l.cell_width = o.marker_size + 2 * (quiet + kCutClearance);
  l.cell_height = l.cell_width + o.label_height;
  // Footer from the bottom margin up; the grid fills what is left.
  l.footer_y = l.page_height - o.margin;
  l.bar_length = o.scale_bar_length;
  l.bar_height = kBarHeight;
  l.bar_x = o.margin;
  l.bar_y = l.footer_y - kFooterText - kBarHeight;
  const double grid_bottom = l.bar_y - kTickHeight - kFooterGap;
  const double avail_w = l.page_width - 2 * o.margin;
  const double avail_h = grid_bottom - o.margin;
  if (l.bar_length > avail_w)
    return MakeError("a " + FormatMm(l.bar_length) + " scale bar does not fit in the page's " +
                     FormatMm(avail_w) + " printable width");
  const double eps = 1e-9;  // an exact fit is a fit
  l.columns = static_cast<int>(std::floor((avail_w + eps) / l.cell_width));
  l.rows = static_cast<int>(std::floor((avail_h + eps) / l.cell_height));
  if (l.columns < 1 || l.rows < 1) {
    // cell = s * (1 + 2 q / (bits + 2)) + 2 clearance (+ label): the largest s that fits.
    const double k = 1.0 + 2.0 * o.quiet_zone_modules / (l.bits + 2);
    const double s_max = (std::min(avail_w, avail_h - o.label_height) - 2 * kCutClearance) / k;
    return MakeError("a " + FormatMm(o.marker_size) + " marker does not fit on one " +
                     (a4 ? "A4" : "Letter") + " page: 0 fit (its cut-out is " +
                     FormatMm(l.cell_width) + " x " + FormatMm(l.cell_height) +
                     ", the printable area " + FormatMm(avail_w) + " x " + FormatMm(avail_h) +
                     " with " + FormatMm(o.margin) + " margins); the largest that fits is " +
                     FormatMm(std::floor(s_max / kMm) * kMm));
  }
  const int per_page = l.PerPage();
  l.pages = (static_cast<int>(o.ids.size()) + per_page - 1) / per_page;
  // Centre the grid horizontally; top-aligned under the top margin.
  l.grid_x = o.margin + 0.5 * (avail_w - l.columns * l.cell_width);
  l.grid_y = o.margin;
  const double inset = quiet + kCutClearance;
  for (size_t i = 0; i < o.ids.size(); ++i) {
    const int k = static_cast<int>(i) % per_page;
    PlacedMarker m;
    m.id = o.ids[i];
    m.page = static_cast<int>(i) / per_page;
    m.x = l.grid_x + (k % l.columns) * l.cell_width + inset;
    m.y = l.grid_y + (k / l.columns) * l.cell_height + inset;
    m.size = o.marker_size;
    l.markers.push_back(m);
  }
  return l;
}

std::string FormatMm(double metres) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g mm", metres / kMm);
  return buf;
}

Result<double> ParseLength(const std::string& text) {
  const char* s = text.c_str();
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(s, &end);
  const std::string bad = "size '" + text + "': ";
  if (end == s || errno != 0 || !std::isfinite(v))
    return MakeError(bad + "not a length (give a number and a unit: 40mm, 4cm or 0.04m)");
  std::string unit(end);
  unit.erase(
      std::remove_if(unit.begin(), unit.end(), [](unsigned char c) { return std::isspace(c); }),
      unit.end());
  double scale = 0.0;
  if (unit == "mm") scale = 1e-3;
  if (unit == "cm") scale = 1e-2;
  if (unit == "m") scale = 1.0;
  if (scale == 0.0)
    return MakeError(bad + (unit.empty() ? "no unit" : "unknown unit '" + unit + "'") +
                     " (accepted: mm, cm, m; e.g. 40mm)");
  if (!(v > 0.0)) return MakeError(bad + "must be > 0");
  return v * scale;
}

Result<std::vector<int>> ParseIdList(const std::string& text) {
  std::vector<int> ids;
  std::set<int> seen;
  const std::string bad = "ids '" + text + "': ";
  size_t pos = 0;
  auto number = [&](const std::string& part, size_t* at, long* out) {
    size_t i = *at;
    while (i < part.size() && std::isdigit(static_cast<unsigned char>(part[i]))) ++i;
    if (i == *at || i - *at > 9) return false;
    *out = std::stol(part.substr(*at, i - *at));
    *at = i;
    return true;
  };
  while (pos <= text.size()) {
    const size_t comma = std::min(text.find(',', pos), text.size());
    std::string part = text.substr(pos, comma - pos);
    part.erase(
        std::remove_if(part.begin(), part.end(), [](unsigned char c) { return std::isspace(c); }),
        part.end());
    long lo = 0, hi = 0;
    size_t at = 0;
    if (!number(part, &at, &lo))
      return MakeError(bad + "'" + part + "' is not an id or a range (e.g. 0-11,20,30-33)");
    hi = lo;
    if (at < part.size() && part[at] == '-') {
      ++at;
      if (!number(part, &at, &hi))
        return MakeError(bad + "'" + part + "' is not a range (e.g. 0-11)");
    }
    if (at != part.size())
      return MakeError(bad + "'" + part + "' is not an id or a range (e.g. 0-11,20,30-33)");
    if (hi < lo) return MakeError(bad + "range '" + part + "' runs backwards");
    if (hi - lo >= 100000) return MakeError(bad + "range '" + part + "' is too long");
    for (long id = lo; id <= hi; ++id) {
      if (!seen.insert(static_cast<int>(id)).second)
        return MakeError(bad + "id " + std::to_string(id) + " given twice");
      ids.push_back(static_cast<int>(id));
    }
    pos = comma + 1;
  }
  return ids;
}

std::string MarkerSizesSnippet(const MarkerSheetLayout& l) {
  std::string json = "\"marker_sizes\": {";
  std::string flag = "--marker-sizes ";
  for (size_t i = 0; i < l.markers.size(); ++i) {
    const std::string id = std::to_string(l.markers[i].id);
    const std::string size = Number(l.markers[i].size);
    json += (i ? ", \"" : "\"") + id + "\": " + size;
    flag += (i ? "," : "") + id + ":" + size;
  }
  json += "}";
  const std::string size = l.markers.empty() ? "0" : Number(l.markers[0].size);
  return "# detections header (docs/formats.md): dictionary and per-id sizes, m\n"
         "\"dictionary\": \"" +
         l.dictionary + "\", " + json +
         "\n"
         "# mctrack detect / recalibrate: every marker this size (--marker-sizes: only these)\n"
         "--dictionary " +
         l.dictionary + " --marker-size " + size + "\n" + flag + "\n";
}

}  // namespace mct::tools

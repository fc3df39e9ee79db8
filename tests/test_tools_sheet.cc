// Marker sheets (tools/marker_sheet.h): the layout and its parsers, and the rendered PDF and SVG
// measured: rasterised by OTHER programs (poppler's pdftoppm, librsvg's rsvg-convert) at a known
// DPI, the markers found by our detector and their sides, positions and the scale bar measured
// back in millimetres.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <string>

#include <opencv2/imgcodecs.hpp>

#include "core/markers/detector.h"
#include "tests/support/config_temp_dir.h"
#include "tools/marker_sheet.h"

namespace mct::tools {
namespace {

MarkerSheetOptions Sheet(const std::string& ids, double size_m) {
  MarkerSheetOptions o;
  o.ids = *ParseIdList(ids);
  o.marker_size = size_m;
  return o;
}

TEST(MarkerSheet, LayoutFitsThePrintableAreaWithoutOverlap) {
  for (const char* paper : {"a4", "letter"}) {
    MarkerSheetOptions o = Sheet("0-49", 0.03);
    o.paper = paper;
    auto l = LayoutMarkerSheet(o);
    ASSERT_TRUE(l.ok()) << l.error().message;
    EXPECT_NEAR(l->page_width, std::string(paper) == "a4" ? 0.210 : 0.2159, 1e-12);
    EXPECT_NEAR(l->page_height, std::string(paper) == "a4" ? 0.297 : 0.2794, 1e-12);
    EXPECT_EQ(l->dictionary, "DICT_4X4_50");
    EXPECT_NEAR(l->module, 0.03 / 6, 1e-15);
    ASSERT_EQ(l->markers.size(), 50u);
    EXPECT_EQ(l->pages, (50 + l->PerPage() - 1) / l->PerPage());
    std::map<int, int> per_page;
    for (size_t i = 0; i < l->markers.size(); ++i) {
      const PlacedMarker& m = l->markers[i];
      EXPECT_EQ(m.id, static_cast<int>(i));  // in the given order
      ++per_page[m.page];
      // The black square, its quiet zone and its label stay inside the margins and above the
      // scale bar.
      const double q = o.quiet_zone_modules * l->module;
      EXPECT_GE(m.x - q, o.margin - 1e-12);
      EXPECT_GE(m.y - q, o.margin - 1e-12);
      EXPECT_LE(m.x + m.size + q, l->page_width - o.margin + 1e-12);
      EXPECT_LT(m.y + m.size + q + o.label_height, l->bar_y);
      for (size_t j = 0; j < i; ++j) {
        const PlacedMarker& n = l->markers[j];
        if (n.page != m.page) continue;
        const bool apart = std::abs(m.x - n.x) >= l->cell_width - 1e-12 ||
                           std::abs(m.y - n.y) >= l->cell_height - 1e-12;
        EXPECT_TRUE(apart) << m.id << " and " << n.id << " overlap";
      }
    }
    for (const auto& [page, n] : per_page) EXPECT_LE(n, l->PerPage()) << page;
    EXPECT_GT(l->pages, 1);
  }
}

TEST(MarkerSheet, RefusesWhatCannotBePrinted) {
  auto unknown = LayoutMarkerSheet([] {
    MarkerSheetOptions o = Sheet("0", 0.04);
    o.dictionary = "DICT_9X9_1";
    return o;
  }());
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.error().message.find("unknown dictionary 'DICT_9X9_1'"), std::string::npos);
  MarkerSheetOptions april = Sheet("0-586,587", 0.02);
  april.dictionary = "APRILTAG_36h11";  // 587 markers: ids 0-586
  auto out_of_range = LayoutMarkerSheet(april);
  ASSERT_FALSE(out_of_range.ok());
  EXPECT_EQ(out_of_range.error().message, "id 587 is not in DICT_APRILTAG_36h11 (ids 0-586)");
  // Too large: "0 fit" and the largest size that does, which must itself fit (and 1 mm more
  // must not).
  auto big = LayoutMarkerSheet(Sheet("0", 0.2));
  ASSERT_FALSE(big.ok());
  const std::string& msg = big.error().message;
  EXPECT_NE(msg.find("0 fit"), std::string::npos) << msg;
  const size_t at = msg.find("largest that fits is ");
  ASSERT_NE(at, std::string::npos) << msg;
  const double largest_mm = std::atof(msg.c_str() + at + 21);
  EXPECT_GT(largest_mm, 100);
  EXPECT_TRUE(LayoutMarkerSheet(Sheet("0", largest_mm * 1e-3)).ok()) << largest_mm;
  EXPECT_FALSE(LayoutMarkerSheet(Sheet("0", (largest_mm + 1) * 1e-3)).ok()) << largest_mm;
  std::string why;
  MarkerSheetOptions bad = Sheet("0", 0.04);
  bad.paper = "a3";
  EXPECT_FALSE(bad.Check(&why));
  EXPECT_NE(why.find("a4 or letter"), std::string::npos);
  bad = Sheet("0", 0.04);
  bad.quiet_zone_modules = 0.5;
  EXPECT_FALSE(bad.Check(&why));
  EXPECT_TRUE(MarkerSheetOptions{}.ids.empty());
  EXPECT_FALSE(MarkerSheetOptions{}.Check(&why));  // no ids
  EXPECT_TRUE(Sheet("0", 0.04).Check(&why));
}

TEST(MarkerSheet, ParsesLengthsWithUnitsOnly) {
  EXPECT_DOUBLE_EQ(*ParseLength("40mm"), 0.04);
  EXPECT_DOUBLE_EQ(*ParseLength("4 cm"), 0.04);
  EXPECT_DOUBLE_EQ(*ParseLength("0.04m"), 0.04);
  EXPECT_DOUBLE_EQ(*ParseLength("2.5e1mm"), 0.025);
  for (const char* bad : {"40", "40in", "40 mm2", "-4mm", "0mm", "mm", "", "nanmm", "1e999mm"})
    EXPECT_FALSE(ParseLength(bad).ok()) << bad;
  EXPECT_NE(ParseLength("40").error().message.find("no unit"), std::string::npos);
  EXPECT_NE(ParseLength("40in").error().message.find("unknown unit 'in'"), std::string::npos);
}

TEST(MarkerSheet, ParsesIdLists) {
  EXPECT_EQ(*ParseIdList("0-3"), (std::vector<int>{0, 1, 2, 3}));
  EXPECT_EQ(*ParseIdList("7, 2,4-5"), (std::vector<int>{7, 2, 4, 5}));
  for (const char* bad : {"", "3-1", "-1", "1,,2", "a", "1-2-3", "1,1", "0-3,2", "1-"})
    EXPECT_FALSE(ParseIdList(bad).ok()) << bad;
}

TEST(MarkerSheet, SnippetIsTheDetectionsHeadersKeys) {
  auto l = LayoutMarkerSheet(Sheet("3,4", 0.025));
  ASSERT_TRUE(l.ok());
  const std::string s = MarkerSizesSnippet(*l);
  EXPECT_NE(s.find("\"dictionary\": \"DICT_4X4_50\", \"marker_sizes\": {\"3\": 0.025, \"4\": "
                   "0.025}"),
            std::string::npos)
      << s;
  EXPECT_NE(s.find("--dictionary DICT_4X4_50 --marker-size 0.025\n--marker-sizes 3:0.025,4:0.025"),
            std::string::npos)
      << s;
}

// ---- Rendered sheets, measured ----

// MCT_SHEET_DPI overrides every test's resolution (docs/benchmarks.md: 1200 dpi figures).
double Dpi(double dflt) {
  const char* e = std::getenv("MCT_SHEET_DPI");
  return e ? std::atof(e) : dflt;
}

int Run(const std::string& command) { return std::system((command + " >/dev/null 2>&1").c_str()); }

struct Measured {
  double worst_side_mm = 0, worst_position_mm = 0, bar_mm = 0, darkest_quiet = 255;
};

// The quiet zone of the marker at (x0, y0) px, side s_px, width q_px: the darkest pixel, 2 px
// clear of its edges (anti-aliasing).
double DarkestInQuietZone(const cv::Mat& gray, double x0, double y0, double s_px, double q_px) {
  const cv::Rect outer(static_cast<int>(x0 - q_px + 2), static_cast<int>(y0 - q_px + 2),
                       static_cast<int>(s_px + 2 * q_px - 4),
                       static_cast<int>(s_px + 2 * q_px - 4));
  const cv::Rect inner(static_cast<int>(x0 - 2), static_cast<int>(y0 - 2),
                       static_cast<int>(s_px + 4), static_cast<int>(s_px + 4));
  double darkest = 255;
  for (int y = std::max(0, outer.y); y < std::min(gray.rows, outer.y + outer.height); ++y)
    for (int x = std::max(0, outer.x); x < std::min(gray.cols, outer.x + outer.width); ++x)
      if (!inner.contains({x, y}))
        darkest = std::min<double>(darkest, gray.at<unsigned char>(y, x));
  return darkest;
}

// Finds every marker in the raster of `page` and measures it against the layout: each id of the
// page found once and no other id, sides and positions in mm, the quiet zones, the scale bar.
Measured MeasurePage(const std::string& image, double dpi, const MarkerSheetLayout& l, int page,
                     const MarkerSheetOptions& o) {
  Measured out;
  const double mm_per_px = 25.4 / dpi;
  const cv::Mat gray = cv::imread(image, cv::IMREAD_GRAYSCALE);
  EXPECT_FALSE(gray.empty()) << image;
  if (gray.empty()) return out;
  EXPECT_NEAR(gray.cols, l.page_width * 1e3 / mm_per_px, 1.0);
  EXPECT_NEAR(gray.rows, l.page_height * 1e3 / mm_per_px, 1.0);
  MarkerDetectorOptions d;
  d.dictionary = o.dictionary;
  auto detector = MarkerDetector::Create(d);
  EXPECT_TRUE(detector.ok());
  const std::vector<MarkerObservation> found = (*detector)->Detect(gray);
  std::map<int, const PlacedMarker*> want;
  for (const PlacedMarker& m : l.markers)
    if (m.page == page) want[m.id] = &m;
  std::map<int, int> seen;
  for (const MarkerObservation& f : found) ++seen[f.id];
  for (const auto& [id, n] : seen) {
    EXPECT_TRUE(want.count(id)) << "id " << id << " was not requested on page " << page;
    EXPECT_EQ(n, 1) << "id " << id << " found " << n << " times";
  }
  for (const auto& [id, m] : want) EXPECT_EQ(seen.count(id), 1u) << "id " << id << " not found";
  for (const MarkerObservation& f : found) {
    if (!want.count(f.id)) continue;
    const PlacedMarker& m = *want[f.id];
    for (int k = 0; k < 4; ++k) {
      const double side_mm = (f.corners[(k + 1) % 4] - f.corners[k]).norm() * mm_per_px;
      out.worst_side_mm = std::max(out.worst_side_mm, std::abs(side_mm - m.size * 1e3));
    }
    // c0 is the top-left corner of the square as printed; OpenCV's pixel centres are at
    // integer coordinates, so the page's edge is at -0.5 px.
    const Eigen::Vector2d c0_mm = (f.corners[0] + Eigen::Vector2d(0.5, 0.5)) * mm_per_px;
    out.worst_position_mm =
        std::max(out.worst_position_mm, (c0_mm - Eigen::Vector2d(m.x, m.y) * 1e3).norm());
    out.darkest_quiet = std::min(
        out.darkest_quiet, DarkestInQuietZone(gray, m.x * 1e3 / mm_per_px, m.y * 1e3 / mm_per_px,
                                              m.size * 1e3 / mm_per_px,
                                              o.quiet_zone_modules * l.module * 1e3 / mm_per_px));
  }
  // The scale bar: darkness summed along its middle row = its length (anti-aliased ends count
  // their covered fraction), in a window 5 mm wider than the bar on each side.
  const int row = static_cast<int>((l.bar_y + 0.5 * l.bar_height) * 1e3 / mm_per_px);
  const int x_begin = static_cast<int>((l.bar_x * 1e3 - 5) / mm_per_px);
  const int x_end = static_cast<int>(((l.bar_x + l.bar_length) * 1e3 + 5) / mm_per_px);
  double dark_px = 0;
  for (int x = std::max(0, x_begin); x < std::min(gray.cols, x_end); ++x)
    dark_px += (255.0 - gray.at<unsigned char>(row, x)) / 255.0;
  out.bar_mm = dark_px * mm_per_px;
  return out;
}

// Writes the sheet, rasterises it with `rasterise` (printf pattern: sheet, output root, dpi; it
// writes <root>.pgm/.png, or <root>-<page>.pgm for several pages) and measures every page.
void CheckRendered(const MarkerSheetOptions& o, const std::string& ext, double dpi,
                   const std::string& rasterise, const std::string& image_ext, double side_mm,
                   int pages) {
  mct::testing::ConfigTempDir dir;
  const std::string sheet = dir.File("sheet." + ext);
  auto written = WriteMarkerSheet(o, sheet);
  ASSERT_TRUE(written.ok()) << written.error().message;
  ASSERT_EQ(written->layout.pages, pages);
  char cmd[1024];
  std::snprintf(cmd, sizeof cmd, rasterise.c_str(), sheet.c_str(), dir.File("page").c_str(), dpi);
  ASSERT_EQ(Run(cmd), 0) << cmd << " failed: poppler-utils and librsvg2-bin are in tools/setup";
  for (int page = 0; page < pages; ++page) {
    const std::string image = dir.File(
        pages == 1 ? "page." + image_ext : "page-" + std::to_string(page + 1) + "." + image_ext);
    const Measured m = MeasurePage(image, dpi, written->layout, page, o);
    std::printf(
        "%s %s page %d at %.0f dpi: worst side error %.4f mm, worst position error %.4f "
        "mm, scale bar %.4f mm (want %.1f), darkest quiet-zone pixel %.0f\n",
        ext.c_str(), o.dictionary.c_str(), page + 1, dpi, m.worst_side_mm, m.worst_position_mm,
        m.bar_mm, written->layout.bar_length * 1e3, m.darkest_quiet);
    EXPECT_LT(m.worst_side_mm, side_mm);
    EXPECT_LT(m.worst_position_mm, 2 * side_mm);
    EXPECT_NEAR(m.bar_mm, written->layout.bar_length * 1e3, side_mm);
    EXPECT_GE(m.darkest_quiet, 250);
  }
}

// pdftoppm writes PGM with -gray (PNG encoding a 35 Mpx page would take ~2 s).
TEST(MarkerSheetRendered, PdfThroughPopplerMeasuresBack) {
  CheckRendered(Sheet("0-11", 0.04), "pdf", Dpi(600),
                "pdftoppm -r %3$.0f -gray -singlefile '%1$s' '%2$s'", "pgm", 0.1, 1);
}

// An AprilTag family through the other rasteriser, at 300 dpi: rsvg-convert writes PNG only
// (2 s of encoding at 600 dpi), and from ~400 dpi on (id 101 >= 472 px across) our detector
// reports id 101 twice, on the square and on a candidate ~7 px inside it (OpenCV 4.6's adaptive
// threshold; docs/benchmarks.md, "Marker sheets"), which this test would rightly fail.
TEST(MarkerSheetRendered, SvgThroughLibrsvgMeasuresBack) {
  MarkerSheetOptions o = Sheet("100-111", 0.03);
  o.dictionary = "APRILTAG_36h11";
  CheckRendered(o, "svg", Dpi(300),
                "rsvg-convert --dpi-x %3$.0f --dpi-y %3$.0f -f png -o '%2$s.png' '%1$s'", "png",
                0.1, 1);
}

// Several pages, each with its own ids, on Letter (coarse: ids and sides within 0.25 mm).
TEST(MarkerSheetRendered, PdfPagesHoldTheirIds) {
  MarkerSheetOptions o = Sheet("0-29", 0.03);
  o.dictionary = "5X5_100";
  o.paper = "letter";
  CheckRendered(o, "pdf", Dpi(100), "pdftoppm -r %3$.0f -gray '%1$s' '%2$s'", "pgm", 0.25, 2);
}

}  // namespace
}  // namespace mct::tools

// mctrack markers: printable marker sheets (PDF or SVG) at exact physical scale, and the
// marker-size snippet the detections file and `mctrack detect` take for them.
#include <algorithm>
#include <cctype>
#include <cstdio>

#include "config/output_set.h"
#include "tools/common.h"
#include "tools/marker_sheet.h"

namespace mct::tools {
namespace {

struct MarkersArgs {
  MarkerSheetOptions options;
  std::string ids;
  std::string size;
  std::string margin;
  std::string out;
  bool overwrite = false;
};

int Markers(MarkersArgs a) {
  const std::string cmd = "markers";
  auto ids = ParseIdList(a.ids);
  if (!ids.ok()) return Fail(cmd, ids.error().message);
  auto size = ParseLength(a.size);
  if (!size.ok()) return Fail(cmd, size.error().message);
  MarkerSheetOptions o = a.options;
  o.ids = *ids;
  o.marker_size = *size;
  std::transform(o.paper.begin(), o.paper.end(), o.paper.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (!a.margin.empty()) {
    auto margin = ParseLength(a.margin);
    if (!margin.ok()) return Fail(cmd, "--margin: " + margin.error().message);
    o.margin = *margin;
  }
  // Layout errors (unknown dictionary, ids, fit) before anything touches OUT.
  auto layout = LayoutMarkerSheet(o);
  if (!layout.ok()) return Fail(cmd, layout.error().message);
  if (auto s = CheckMarkerSheetOutput(*layout, a.out); !s.ok()) return Fail(cmd, s.error().message);
  if (auto s = CheckOutputFile(a.out, a.overwrite); !s.ok()) return Fail(cmd, s.error().message);
  std::string backup;
  if (auto s = KeepBackup(a.out, &backup); !s.ok()) return Fail(cmd, s.error().message);
  auto r = WriteMarkerSheet(o, a.out);
  if (!r.ok()) return Fail(cmd, r.error().message);
  const MarkerSheetLayout& l = r->layout;
  std::printf("%zu markers (%s, black square %.4g mm, %d x %d per %s page) on %d page%s -> %s%s\n",
              l.markers.size(), l.dictionary.c_str(), o.marker_size * 1e3, l.columns, l.rows,
              o.paper == "letter" ? "Letter" : "A4", l.pages, l.pages == 1 ? "" : "s",
              a.out.c_str(), backup.empty() ? "" : (" (previous: " + backup + ")").c_str());
  std::printf("Print at 100 %% (no fit to page); the scale bar must measure %.4g mm.\n",
              l.bar_length * 1e3);
  std::printf("%s", MarkerSizesSnippet(l).c_str());
  return 0;
}

}  // namespace

void RegisterMarkers(CLI::App& app, int* exit_code) {
  auto a = std::make_shared<MarkersArgs>();
  CLI::App* sub = app.add_subcommand(
      "markers",
      "Write printable marker sheets (PDF, several pages if needed, or a one-page SVG) at exact "
      "physical scale: each marker's black square is --size on paper printed at 100 %, with a "
      "white quiet zone round it, its id label under the quiet zone, dashed cut lines round "
      "each marker and a scale bar on every page to check the printer. Prints the matching "
      "marker sizes for the detections file and mctrack detect/recalibrate.");
  MarkerSheetOptions& o = a->options;
  sub->add_option("--dictionary", o.dictionary,
                  "OpenCV predefined dictionary, with or without DICT_: 4X4_50 .. 7X7_1000, "
                  "ARUCO_ORIGINAL, APRILTAG_16h5, APRILTAG_25h9, APRILTAG_36h10, APRILTAG_36h11")
      ->required();
  sub->add_option("--ids", a->ids, "Marker ids, ranges and lists: 0-11 or 0,3,5-7")->required();
  sub->add_option("--size", a->size,
                  "Side of the black square (what --marker-size means elsewhere), with a unit: "
                  "40mm, 4cm, 0.04m")
      ->required();
  sub->add_option("--out", a->out, "Output file, .pdf or .svg")->required();
  sub->add_option("--paper", o.paper, "a4 (210 x 297 mm) or letter (8.5 x 11 in)")
      ->capture_default_str();
  sub->add_option("--margin", a->margin,
                  "Unprinted page border (printers cannot print the outer few mm), default 10mm");
  sub->add_option("--quiet-zone", o.quiet_zone_modules,
                  "White border round each black square, in modules (>= 1)")
      ->capture_default_str();
  sub->add_flag(kOverwriteFlag, a->overwrite, kOverwriteHelp);
  sub->callback([a, exit_code] { *exit_code = Markers(*a); });
}

}  // namespace mct::tools

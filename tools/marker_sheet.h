// Printable marker sheets (`mctrack markers`): the page layout, pure geometry in metres
// (LayoutMarkerSheet), and its rendering to PDF or SVG through cairo at exact physical scale
// (WriteMarkerSheet). Page coordinates: origin at the top-left corner of the page, x right,
// y down, metres.
#pragma once

#include <string>
#include <vector>

#include "core/base/result.h"

namespace mct::tools {

struct MarkerSheetOptions {
  std::string dictionary = "DICT_4X4_50";  // any name core/markers/dictionary.h accepts
  std::vector<int> ids;                    // printed in this order; unique, in the dictionary
  double marker_size = 0.04;               // side of the black square (the detector's size), m
  std::string paper = "a4";                // a4 (210 x 297 mm) or letter (8.5 x 11 in)
  // Unprinted border of the page: most printers cannot print the outer ~5 mm.
  double margin = 0.010;  // m
  // White border round the black square, in modules (a module is marker_size / (bits + 2)).
  // The detector needs >= 1 module of contrast outside the black border.
  double quiet_zone_modules = 1.0;
  double label_height = 0.004;      // band under the quiet zone for the id label, m
  double scale_bar_length = 0.100;  // printed on every page, m
  bool Check(std::string* why) const;
};

struct PlacedMarker {
  int id = 0;
  int page = 0;    // 0-based
  double x = 0.0;  // top-left corner of the black square, m
  double y = 0.0;
  double size = 0.0;  // side of the black square, m
};

struct MarkerSheetLayout {
  std::string dictionary;  // canonical, with DICT_ (e.g. DICT_4X4_50)
  int bits = 0;            // data bits per side (4 for 4X4); the square has bits + 2 modules
  double module = 0.0;     // m
  double page_width = 0.0, page_height = 0.0;  // m
  double cell_width = 0.0, cell_height = 0.0;  // one marker's cut-out: quiet zone + label, m
  double grid_x = 0.0, grid_y = 0.0;           // top-left corner of the cell grid, m
  int columns = 0, rows = 0;                   // cells per page
  int pages = 0;
  std::vector<PlacedMarker> markers;
  // The scale bar (a solid black rectangle) and the footer line under it, same on every page.
  double bar_x = 0.0, bar_y = 0.0, bar_length = 0.0, bar_height = 0.0;
  double footer_y = 0.0;  // baseline of the footer text, m
  int PerPage() const { return columns * rows; }
};

// Errors: an unknown dictionary, an id outside it, duplicate ids, markers that do not fit on the
// paper (with how many fit and the largest size that would).
Result<MarkerSheetLayout> LayoutMarkerSheet(const MarkerSheetOptions& options);

struct MarkerSheetSummary {
  MarkerSheetLayout layout;
  std::string path;
  std::string format;  // "pdf" or "svg"
  long bytes = 0;
};

// The output's name must end in .pdf or .svg, and an SVG holds one page: checked before
// anything is written (also by WriteMarkerSheet).
Status CheckMarkerSheetOutput(const MarkerSheetLayout& layout, const std::string& path);

// Renders the layout to `path` (.pdf: one page per layout page; .svg: one page only, more is an
// error naming PDF), written atomically (config/atomic_file.h).
Result<MarkerSheetSummary> WriteMarkerSheet(const MarkerSheetOptions& options,
                                            const std::string& path);

// "40mm", "4 cm", "0.04m" -> metres; a bare number or another unit is an error.
Result<double> ParseLength(const std::string& text);
inline constexpr double kMm = 0.001;  // metres
// 0.0405 -> "40.5 mm" (4 significant digits): lengths in messages and on the sheet.
std::string FormatMm(double metres);
// "0-11", "0,3,5-7" -> ids in that order; empty, reversed ranges, negatives, duplicates refused.
Result<std::vector<int>> ParseIdList(const std::string& text);
// What the detections file and `mctrack detect|recalibrate` take for these markers
// (docs/formats.md: the header's "dictionary" and "marker_sizes" {"<id>": size}).
std::string MarkerSizesSnippet(const MarkerSheetLayout& layout);

}  // namespace mct::tools

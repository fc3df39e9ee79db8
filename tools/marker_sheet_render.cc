// Rendering of a marker sheet with cairo's PDF and SVG surfaces. User space is metres on the
// page (cairo's surfaces are sized in points, 1/72 in), so every length is exact on paper when
// printed at 100 %.
#include <cairo-pdf.h>
#include <cairo-svg.h>
#include <cairo.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <string>

#include "config/atomic_file.h"
#include "core/markers/dictionary.h"
#include "tools/marker_sheet.h"

namespace mct::tools {
namespace {

constexpr double kPointsPerMetre = 72.0 / 0.0254;

cairo_status_t AppendToString(void* closure, const unsigned char* data, unsigned int length) {
  static_cast<std::string*>(closure)->append(reinterpret_cast<const char*>(data), length);
  return CAIRO_STATUS_SUCCESS;
}

// All black modules of one marker as ONE filled path: adjacent modules share edges, and a
// single non-zero fill of their union leaves no anti-aliasing seam between them (separate fills
// would, in every rasteriser).
void DrawMarker(cairo_t* cr, const MarkerBits& bits, const PlacedMarker& m) {
  const int cells = bits.n + 2;
  const double module = m.size / cells;
  for (int r = 0; r < cells; ++r)
    for (int c = 0; c < cells; ++c) {
      const bool border = r == 0 || c == 0 || r == cells - 1 || c == cells - 1;
      if (border || bits.BorderColoured(r - 1, c - 1))
        cairo_rectangle(cr, m.x + c * module, m.y + r * module, module, module);
    }
  cairo_set_source_rgb(cr, 0, 0, 0);
  cairo_set_fill_rule(cr, CAIRO_FILL_RULE_WINDING);
  cairo_fill(cr);
}

// Text centred on (x, y_baseline), shrunk to fit max_width.
void CentredText(cairo_t* cr, const std::string& text, double x, double y, double size,
                 double max_width) {
  cairo_set_font_size(cr, size);
  cairo_text_extents_t e;
  cairo_text_extents(cr, text.c_str(), &e);
  if (e.x_advance > max_width && e.x_advance > 0) {
    cairo_set_font_size(cr, size * max_width / e.x_advance);
    cairo_text_extents(cr, text.c_str(), &e);
  }
  cairo_move_to(cr, x - 0.5 * e.x_advance, y);
  cairo_show_text(cr, text.c_str());
}

// Dashed grey lines on the cell boundaries of the rows in use.
void DrawCutLines(cairo_t* cr, const MarkerSheetLayout& l, int on_page) {
  const int rows = (on_page + l.columns - 1) / l.columns;
  const double w = l.columns * l.cell_width, h = rows * l.cell_height;
  for (int c = 0; c <= l.columns; ++c) {
    cairo_move_to(cr, l.grid_x + c * l.cell_width, l.grid_y);
    cairo_rel_line_to(cr, 0, h);
  }
  for (int r = 0; r <= rows; ++r) {
    cairo_move_to(cr, l.grid_x, l.grid_y + r * l.cell_height);
    cairo_rel_line_to(cr, w, 0);
  }
  const double dash[] = {2 * kMm, 1.5 * kMm};
  cairo_set_dash(cr, dash, 2, 0);
  cairo_set_line_width(cr, 0.15 * kMm);
  cairo_set_source_rgb(cr, 0.55, 0.55, 0.55);
  cairo_stroke(cr);
  cairo_set_dash(cr, nullptr, 0, 0);
}

// Scale bar: a solid black bar of exactly bar_length (what a ruler checks), 10 mm ticks above.
void DrawFooter(cairo_t* cr, const MarkerSheetLayout& l, int page) {
  cairo_set_source_rgb(cr, 0, 0, 0);
  cairo_rectangle(cr, l.bar_x, l.bar_y, l.bar_length, l.bar_height);
  cairo_fill(cr);
  const double tick_w = 0.2 * kMm;
  for (double t = 0; t <= l.bar_length + 1e-9; t += 10 * kMm) {
    const bool end = t == 0 || std::abs(t - l.bar_length) < 1e-9;
    const double x =
        std::min(std::max(l.bar_x + t - 0.5 * tick_w, l.bar_x), l.bar_x + l.bar_length - tick_w);
    const double h = end ? 1.5 * kMm : 0.8 * kMm;
    cairo_rectangle(cr, x, l.bar_y - h, tick_w, h);
  }
  cairo_fill(cr);
  cairo_set_font_size(cr, 2.4 * kMm);
  const std::string text = "Scale bar " + FormatMm(l.bar_length) +
                           ": print at 100 % (no fit to page) and check it with a "
                           "ruler.   " +
                           l.dictionary + ", black square " + FormatMm(l.markers.front().size) +
                           ".   Page " + std::to_string(page + 1) + " of " +
                           std::to_string(l.pages) + ".   mctrack markers";
  cairo_move_to(cr, l.bar_x, l.footer_y);
  cairo_show_text(cr, text.c_str());
}

struct SurfaceDeleter {
  void operator()(cairo_surface_t* s) const { cairo_surface_destroy(s); }
};
struct ContextDeleter {
  void operator()(cairo_t* c) const { cairo_destroy(c); }
};

bool EndsWith(const std::string& path, const std::string& ext) {
  return path.size() > ext.size() && path.compare(path.size() - ext.size(), ext.size(), ext) == 0;
}

}  // namespace

Status CheckMarkerSheetOutput(const MarkerSheetLayout& l, const std::string& path) {
  const bool pdf = EndsWith(path, ".pdf"), svg = EndsWith(path, ".svg");
  if (!pdf && !svg) return MakeError("'" + path + "': the output must end in .pdf or .svg");
  if (svg && l.pages > 1)
    return MakeError("an SVG file holds one page and these " + std::to_string(l.markers.size()) +
                     " markers need " + std::to_string(l.pages) + " (" +
                     std::to_string(l.PerPage()) + " per page): write a .pdf, or one SVG per " +
                     std::to_string(l.PerPage()) + " ids");
  return OkStatus();
}

Result<MarkerSheetSummary> WriteMarkerSheet(const MarkerSheetOptions& options,
                                            const std::string& path) {
  auto layout = LayoutMarkerSheet(options);
  if (!layout.ok()) return layout.error();
  const MarkerSheetLayout& l = *layout;
  if (auto s = CheckMarkerSheetOutput(l, path); !s.ok()) return s.error();
  const bool pdf = EndsWith(path, ".pdf");
  const auto dict_id = DictionaryIdFromName(l.dictionary);
  const std::vector<MarkerBits> bits = DictionaryBits(*dict_id);
  std::string bytes;
  const double w = l.page_width * kPointsPerMetre, h = l.page_height * kPointsPerMetre;
  std::unique_ptr<cairo_surface_t, SurfaceDeleter> surface(
      pdf ? cairo_pdf_surface_create_for_stream(AppendToString, &bytes, w, h)
          : cairo_svg_surface_create_for_stream(AppendToString, &bytes, w, h));
  if (!pdf) cairo_svg_surface_restrict_to_version(surface.get(), CAIRO_SVG_VERSION_1_1);
  if (pdf)
    cairo_pdf_surface_set_metadata(surface.get(), CAIRO_PDF_METADATA_TITLE,
                                   ("mctrack markers " + l.dictionary).c_str());
  std::unique_ptr<cairo_t, ContextDeleter> cr(cairo_create(surface.get()));
  cairo_t* c = cr.get();
  cairo_scale(c, kPointsPerMetre, kPointsPerMetre);
  cairo_select_font_face(c, "sans-serif", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  const double quiet = options.quiet_zone_modules * l.module;
  for (int page = 0; page < l.pages; ++page) {
    // White paper: SVG viewers and rasterisers default to a transparent page.
    cairo_set_source_rgb(c, 1, 1, 1);
    cairo_paint(c);
    int on_page = 0;
    for (const PlacedMarker& m : l.markers) {
      if (m.page != page) continue;
      ++on_page;
      DrawMarker(c, bits[m.id], m);
      if (options.label_height > 0) {
        // Under the quiet zone, never in it: the label's top stays below y + size + quiet.
        const double font = 0.7 * options.label_height;
        const double baseline = m.y + m.size + quiet + 0.85 * options.label_height;
        cairo_set_source_rgb(c, 0, 0, 0);
        // The dictionary and size too: a cut-out marker keeps what it is.
        const std::string label = "id " + std::to_string(m.id) + "   (" + l.dictionary.substr(5) +
                                  ", " + FormatMm(m.size) + ")";
        CentredText(c, label, m.x + 0.5 * m.size, baseline, font, m.size + 2 * quiet);
      }
    }
    DrawCutLines(c, l, on_page);
    DrawFooter(c, l, page);
    cairo_show_page(c);
  }
  cr.reset();
  cairo_surface_finish(surface.get());
  const cairo_status_t st = cairo_surface_status(surface.get());
  if (st != CAIRO_STATUS_SUCCESS)
    return MakeError("'" + path + "': cairo: " + cairo_status_to_string(st));
  surface.reset();
  if (auto s = WriteFileAtomic(path, bytes); !s.ok()) return s.error();
  MarkerSheetSummary out;
  out.layout = l;
  out.path = path;
  out.format = pdf ? "pdf" : "svg";
  out.bytes = static_cast<long>(bytes.size());
  return out;
}

}  // namespace mct::tools

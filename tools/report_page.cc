// The report page: tools/report/page.html with its CSS, JS and the data filled in. Compiled in
// (cmake/embed_text.cmake), so the page needs nothing but itself: no network, no files.
#include <map>
#include <stdexcept>
#include <string>

#include "tools/report_data.h"

namespace mct::tools {

// tools/report/*, generated into the build dir's report_assets.cc.
extern const char* const kReportPageHtml;
extern const char* const kReportPageCss;
extern const char* const kReportCoreJs;
extern const char* const kReportView3dJs;
extern const char* const kReportPlotsJs;
extern const char* const kReportTablesJs;

namespace {

// Replaces each @MCT_NAME@ of the template by values[NAME], scanning the template only (never
// the inserted text: a camera id reading "@MCT_JS@" stays text). An unknown name is a bug.
std::string Fill(const std::string& page, const std::map<std::string, std::string>& values) {
  std::string out;
  size_t pos = 0;
  while (true) {
    const size_t at = page.find("@MCT_", pos);
    if (at == std::string::npos) break;
    const size_t end = page.find('@', at + 5);
    if (end == std::string::npos) break;
    const std::string name = page.substr(at + 5, end - at - 5);
    auto it = values.find(name);
    if (it == values.end()) throw std::logic_error("report page: unknown placeholder " + name);
    out.append(page, pos, at - pos);
    out += it->second;
    pos = end + 1;
  }
  out.append(page, pos, std::string::npos);
  return out;
}

// JSON inside <script type="application/json">: the HTML parser must never see "</script" or
// "<!--" in it, so every '<' (only ever inside JSON strings) is written as \u003c.
std::string ScriptSafeJson(const nlohmann::ordered_json& data) {
  // Names (paths, ids) may be any bytes: invalid UTF-8 becomes U+FFFD instead of throwing.
  const std::string text = data.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    if (c == '<')
      out += "\\u003c";
    else
      out += c;
  }
  return out;
}

}  // namespace

std::string ReportHtml(const nlohmann::ordered_json& data) {
  const std::string js =
      std::string(kReportCoreJs) + kReportView3dJs + kReportPlotsJs + kReportTablesJs;
  return Fill(kReportPageHtml,
              {{"CSS", kReportPageCss}, {"JS", js}, {"DATA", ScriptSafeJson(data)}});
}

}  // namespace mct::tools

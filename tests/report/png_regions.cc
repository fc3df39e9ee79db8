// Checks a screenshot of the report page (tests/cli/report_html.sh): every plot the page says it
// drew (its MCT-REPORT-STATUS: a box on the page and the colours painted solidly in it) must be
// inside the screenshot and hold at least `min` pixels of each of its colours (within 6 levels per
// channel). Usage: mct_png_regions SCREENSHOT.png STATUS.json; one line per plot, exit 1 if any
// plot is missing from the pixels. mct_png_regions --diff A.png B.png X Y W H prints how many
// pixels of that box differ between two screenshots (e.g. before and after a mouse drag).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

namespace {

constexpr int kTolerance = 6;

bool ParseHex(const std::string& hex, cv::Vec3b* bgr) {
  if (hex.size() != 7 || hex[0] != '#') return false;
  const long v = std::strtol(hex.c_str() + 1, nullptr, 16);
  *bgr = cv::Vec3b(v & 0xff, (v >> 8) & 0xff, (v >> 16) & 0xff);
  return true;
}

long CountColour(const cv::Mat& img, const cv::Rect& r, const cv::Vec3b& c) {
  long n = 0;
  for (int y = r.y; y < r.y + r.height; ++y)
    for (int x = r.x; x < r.x + r.width; ++x) {
      const cv::Vec3b& p = img.at<cv::Vec3b>(y, x);
      if (std::abs(p[0] - c[0]) <= kTolerance && std::abs(p[1] - c[1]) <= kTolerance &&
          std::abs(p[2] - c[2]) <= kTolerance)
        ++n;
    }
  return n;
}

}  // namespace

int Diff(char** argv) {
  const cv::Mat a = cv::imread(argv[2], cv::IMREAD_COLOR),
                b = cv::imread(argv[3], cv::IMREAD_COLOR);
  if (a.empty() || b.empty()) {
    std::fprintf(stderr, "cannot read %s or %s\n", argv[2], argv[3]);
    return 1;
  }
  const cv::Rect box(std::atoi(argv[4]), std::atoi(argv[5]), std::atoi(argv[6]),
                     std::atoi(argv[7]));
  const cv::Rect r = box & cv::Rect(0, 0, std::min(a.cols, b.cols), std::min(a.rows, b.rows));
  long n = 0;
  for (int y = r.y; y < r.y + r.height; ++y)
    for (int x = r.x; x < r.x + r.width; ++x) n += a.at<cv::Vec3b>(y, x) != b.at<cv::Vec3b>(y, x);
  std::printf("%ld of %ld pixels differ\n", n, static_cast<long>(r.area()));
  return 0;
}

int main(int argc, char** argv) {
  if (argc == 8 && std::string(argv[1]) == "--diff") return Diff(argv);
  if (argc != 3) {
    std::fprintf(stderr, "usage: %s SCREENSHOT.png STATUS.json | --diff A.png B.png X Y W H\n",
                 argv[0]);
    return 2;
  }
  const cv::Mat img = cv::imread(argv[1], cv::IMREAD_COLOR);
  if (img.empty()) {
    std::fprintf(stderr, "cannot read the screenshot %s\n", argv[1]);
    return 1;
  }
  std::ifstream in(argv[2]);
  std::stringstream text;
  text << in.rdbuf();
  const auto status = nlohmann::json::parse(text.str(), nullptr, false);
  if (status.is_discarded() || !status.contains("panels") || !status["panels"].is_array()) {
    std::fprintf(stderr, "%s: not a page status\n", argv[2]);
    return 1;
  }
  int failed = 0, checked = 0;
  for (const auto& p : status["panels"]) {
    const std::string name = p.value("name", "?");
    // Inside the box by one pixel: the border and antialiased edges are not the plot.
    const int x0 = static_cast<int>(std::ceil(p.value("x", 0.0))) + 1;
    const int y0 = static_cast<int>(std::ceil(p.value("y", 0.0))) + 1;
    const int x1 = static_cast<int>(std::floor(p.value("x", 0.0) + p.value("w", 0.0))) - 1;
    const int y1 = static_cast<int>(std::floor(p.value("y", 0.0) + p.value("h", 0.0))) - 1;
    if (x1 - x0 < 4 || y1 - y0 < 4 || x0 < 0 || y0 < 0 || x1 > img.cols || y1 > img.rows) {
      std::printf("FAIL %-24s box (%d,%d)-(%d,%d) is empty or outside the %dx%d screenshot\n",
                  name.c_str(), x0, y0, x1, y1, img.cols, img.rows);
      ++failed;
      continue;
    }
    const cv::Rect r(x0, y0, x1 - x0, y1 - y0);
    if (!p.contains("colours") || p["colours"].empty()) {
      std::printf("FAIL %-24s names no colour to look for\n", name.c_str());
      ++failed;
      continue;
    }
    for (const auto& c : p["colours"]) {
      cv::Vec3b bgr;
      const std::string hex = c.value("colour", "");
      const long need = c.value("min", 1L);
      if (!ParseHex(hex, &bgr)) {
        std::printf("FAIL %-24s bad colour '%s'\n", name.c_str(), hex.c_str());
        ++failed;
        continue;
      }
      const long n = CountColour(img, r, bgr);
      const bool ok = n >= need;
      std::printf("%s %-24s %dx%d at (%d,%d): %s %ld px (need %ld)\n", ok ? "ok  " : "FAIL",
                  name.c_str(), r.width, r.height, r.x, r.y, hex.c_str(), n, need);
      failed += ok ? 0 : 1;
      ++checked;
    }
  }
  std::printf("%d colour checks, %d failed\n", checked, failed);
  return failed == 0 && checked > 0 ? 0 : 1;
}

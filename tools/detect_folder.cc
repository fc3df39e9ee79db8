// Parallel detection over the frames of a layout-A folder.
#include "tools/detect_folder.h"

#include <algorithm>
#include <atomic>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <sstream>
#include <thread>

#include "capture/imageio/image_io.h"
#include "config/image_folder.h"
#include "core/markers/dictionary.h"
#include "tools/common.h"
#include "tools/install_response.h"

namespace mct::tools {

Status ParseResponseGamma(const std::string& text, DetectFolderOptions* o) {
  if (text.empty()) return OkStatus();
  if (text == "auto") {
    o->estimate_response = true;
    return OkStatus();
  }
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    double g = 0.0;
    const auto r = std::from_chars(item.data(), item.data() + item.size(), g);
    if (r.ec != std::errc() || r.ptr != item.data() + item.size() || !(g >= 0.2 && g <= 5.0))
      return MakeError("bad --response-gamma '" + item + "' (auto, or numbers in [0.2, 5])");
    o->response_gamma.push_back(g);
  }
  return OkStatus();
}

void PrintResponseEstimates(const DetectionSession& session,
                            const std::vector<ResponseEstimateSummary>& estimates) {
  for (size_t c = 0; c < estimates.size(); ++c) {
    const ResponseEstimateSummary& e = estimates[c];
    if (e.ok && e.linear)
      std::printf("%s: response linear (estimate %.3f +- %.3f cannot be told from 1)\n",
                  session.cameras[c].id.c_str(), e.estimate, e.gamma_se);
    else if (e.ok)
      std::printf("%s: response gamma %.3f +- %.3f (%d markers, %d border samples)\n",
                  session.cameras[c].id.c_str(), e.gamma, e.gamma_se, e.markers_used, e.samples);
    else if (session.ResponseGamma(c) == 1.0)
      std::printf("%s: response not estimated, kept linear: %s\n", session.cameras[c].id.c_str(),
                  e.why.c_str());
    else  // the installed calibration's instead (said by the caller)
      std::printf("%s: response not estimated: %s\n", session.cameras[c].id.c_str(), e.why.c_str());
  }
}

// Strict: each entry is exactly ID:SIZE (no trailing characters, no overflow, size finite > 0).
Result<std::map<int, double>> ParseMarkerSizes(const std::string& text) {
  std::map<int, double> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (item.empty()) continue;
    const auto colon = item.find(':');
    int id = -1;
    double size = 0.0;
    const char* end = item.data() + item.size();
    const auto rid = std::from_chars(item.data(), item.data() + std::min(colon, item.size()), id);
    const auto rsize = colon == std::string::npos
                           ? std::from_chars_result{end, std::errc::invalid_argument}
                           : std::from_chars(item.data() + colon + 1, end, size);
    if (colon == std::string::npos || colon == 0 || rid.ec != std::errc() ||
        rid.ptr != item.data() + colon || id < 0 || rsize.ec != std::errc() || rsize.ptr != end)
      return MakeError("bad --marker-sizes entry '" + item + "' (expected ID:SIZE)");
    if (!(size > 0.0) || !std::isfinite(size))
      return MakeError("marker size of id " + std::to_string(id) + " must be > 0");
    if (!out.emplace(id, size).second)
      return MakeError("--marker-sizes: id " + std::to_string(id) + " given twice");
  }
  return out;
}

namespace {

// One pass over the folder's frames (parallel, one detector per thread): each camera's images
// linearised by its response gamma (ResponseLut8, if not 1), detections into session (if
// non-null) and, if given, every camera's markers into its estimator.
Status DetectPass(const ImageFolder& folder, const DetectFolderOptions& o,
                  const std::vector<double>& gammas, const char* label, DetectionSession* session,
                  std::vector<ResponseEstimator>* estimators) {
  const auto& numbers = folder.frame_numbers;
  const int n = static_cast<int>(numbers.size());
  std::vector<FrameSet> frames(n);
  std::atomic<int> next{0}, done{0};
  std::mutex mutex;
  std::string first_error;
  std::vector<cv::Mat> luts(folder.cameras.size());
  for (size_t c = 0; c < gammas.size() && c < luts.size(); ++c)
    if (gammas[c] != 1.0) luts[c] = ResponseLut8(gammas[c]);
  Progress progress(label, n);
  auto worker = [&]() {
    auto det = MarkerDetector::Create(o.detector);
    if (!det.ok()) {
      std::lock_guard<std::mutex> lock(mutex);
      first_error = det.error().message;
      return;
    }
    for (int i; (i = next.fetch_add(1)) < n;) {
      FrameSet& fs = frames[i];
      fs.frame = numbers[i];
      auto t = folder.t_ns.find(fs.frame);
      fs.t_ns = t != folder.t_ns.end() ? t->second : 0;
      fs.cameras.resize(folder.cameras.size());
      for (size_t c = 0; c < folder.cameras.size(); ++c) {
        const auto& cam = folder.cameras[c];
        auto it = cam.frames.find(fs.frame);
        if (it == cam.frames.end()) continue;  // this camera has no image of the frame
        auto read = imageio::ReadImageGray(it->second);
        if (!read.ok()) {
          std::lock_guard<std::mutex> lock(mutex);
          if (first_error.empty()) first_error = "cannot read image " + read.error().message;
          next = n;
          return;
        }
        cv::Mat& img = *read;
        if (img.cols != cam.camera.width || img.rows != cam.camera.height) {
          std::lock_guard<std::mutex> lock(mutex);
          if (first_error.empty())
            first_error = it->second + ": image is " + std::to_string(img.cols) + "x" +
                          std::to_string(img.rows) + " but calib.xml says " +
                          std::to_string(cam.camera.width) + "x" +
                          std::to_string(cam.camera.height);
          next = n;
          return;
        }
        if (!luts[c].empty()) cv::LUT(img, luts[c], img);  // linear light for every stage
        fs.cameras[c] = (*det)->Detect(img, &cam.camera);
        if (estimators) {
          std::lock_guard<std::mutex> lock(mutex);
          (*estimators)[c].Add(img, fs.cameras[c]);
        }
      }
      const int d = ++done;
      std::lock_guard<std::mutex> lock(mutex);
      progress.Update(d);
    }
  };
  RunOnThreads(o.threads, worker);
  if (!first_error.empty()) return MakeError(first_error);
  progress.Done();
  if (session) session->frames = std::move(frames);
  return OkStatus();
}

}  // namespace

Result<DetectionSession> DetectImageFolder(const std::string& dir, const DetectFolderOptions& o,
                                           std::vector<ResponseEstimateSummary>* estimates,
                                           std::vector<std::string>* kept) {
  if (!(o.marker_size > 0.0) || !std::isfinite(o.marker_size))
    return MakeError("--marker-size must be > 0 (metres)");
  std::string why;
  if (!o.detector.Check(&why)) return MakeError(why);
  if (o.estimate_response && !o.response.Check(&why)) return MakeError("response: " + why);
  auto folder = ReadImageFolder(dir);
  if (!folder.ok()) return folder.error();
  const size_t cams = folder->cameras.size();
  std::vector<double> gammas = o.response_gamma;
  if (gammas.size() == 1) gammas.assign(cams, gammas[0]);  // one value: every camera
  if (!o.estimate_response && !gammas.empty() && gammas.size() != cams)
    return MakeError("--response-gamma: " + std::to_string(o.response_gamma.size()) +
                     " values for " + std::to_string(cams) + " cameras");
  for (double g : o.response_gamma)
    if (!(g >= 0.2 && g <= 5.0)) return MakeError("--response-gamma must be in [0.2, 5]");
  DetectionSession session;
  session.dictionary = o.detector.dictionary;
  session.marker_size = o.marker_size;
  session.marker_sizes = o.marker_sizes;
  std::vector<std::string> ids;
  for (const auto& c : folder->cameras) {
    session.cameras.push_back(c.camera);
    ids.push_back(c.camera.id);
  }
  std::vector<ResponseEstimateSummary> sums;
  if (o.estimate_response) {
    auto dict = DictionaryIdFromName(o.detector.dictionary);
    ResponseEstimateOptions ro = o.response;
    ro.edge_lines = o.detector.edge_lines;
    std::vector<ResponseEstimator> est(cams, ResponseEstimator(ro, DictionaryBits(*dict)));
    if (auto s = DetectPass(*folder, o, {}, "response", nullptr, &est); !s.ok()) return s.error();
    gammas.clear();  // ignored: every camera estimated
    for (size_t c = 0; c < cams; ++c) sums.push_back(est[c].Estimate());
    if (estimates) *estimates = sums;
  }
  gammas = ChooseResponses(ids, gammas, sums, o.installed_response_gamma, kept);
  if (auto s = DetectPass(*folder, o, gammas, "detect", &session, nullptr); !s.ok())
    return s.error();
  bool linear = true;
  for (double g : gammas) linear = linear && g == 1.0;
  if (!linear) session.response_gamma = gammas;
  return session;
}

}  // namespace mct::tools

#include "tools/install_response.h"

#include <cstdio>

namespace mct::tools {

std::map<std::string, double> InstalledResponses(const Calibration& installed) {
  std::map<std::string, double> out;
  for (const CalibratedCamera& c : installed.cameras)
    if (c.response_gamma != 1.0) out[c.camera.id] = c.response_gamma;
  return out;
}

std::vector<double> ChooseResponses(const std::vector<std::string>& ids,
                                    const std::vector<double>& given,
                                    const std::vector<ResponseEstimateSummary>& estimates,
                                    const std::map<std::string, double>& installed,
                                    std::vector<std::string>* kept) {
  std::vector<double> out(ids.size(), 1.0);
  for (size_t c = 0; c < ids.size(); ++c) {
    if (c < given.size()) {
      out[c] = given[c];
    } else if (c < estimates.size() && estimates[c].ok) {
      out[c] = estimates[c].gamma;  // 1 when linear: an estimate too
    } else if (auto it = installed.find(ids[c]); it != installed.end()) {
      out[c] = it->second;
      if (kept) kept->push_back(ids[c]);
    }
  }
  return out;
}

std::vector<std::string> KeepInstalledResponses(const std::map<std::string, double>& installed,
                                                DetectionSession* session) {
  std::vector<std::string> kept;
  for (size_t c = 0; c < session->cameras.size(); ++c) {
    const auto it = installed.find(session->cameras[c].id);
    if (it == installed.end() || session->ResponseGamma(c) != 1.0) continue;
    session->response_gamma.resize(session->cameras.size(), 1.0);
    session->response_gamma[c] = it->second;
    kept.push_back(it->first);
  }
  return kept;
}

std::string KeptResponseLine(const std::string& id, double gamma, const std::string& detections) {
  char g[32];
  std::snprintf(g, sizeof(g), "%g", gamma);
  const std::string line = id + ": response gamma " + g + " kept from the installed calibration";
  if (detections.empty()) return line + " (its images detected with it)";
  return line + ", but its corners in " + detections +
         " were made linear (the header states no response): for corners made with it, "
         "`mctrack detect --response-gamma " +
         g + "`, then recalibrate that file";
}

}  // namespace mct::tools

// `recalibrate --install`: each camera's response (tone curve, cameras[].response_gamma) carried
// over from the installed calibration when this recalibration gives it none. The camera's tone
// curve is its own, not the session's: a recalibration that states none would otherwise install
// it linear, and mctrackd's corner estimator would then sample its pixels as recorded.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "core/geometry/calibration.h"
#include "core/markers/detection.h"
#include "core/markers/response.h"

namespace mct::tools {

// By camera id: the installed calibration's response of each camera that has one (not 1).
std::map<std::string, double> InstalledResponses(const Calibration& installed);

// The response each camera of an image folder (ids, folder order) is detected with: given (one
// per camera, or empty: none given), else its estimate (estimates: one per camera, or empty;
// a failed estimate gives none, a linear one gives 1), else installed's for its id, else 1.
// kept: the ids that took installed's.
std::vector<double> ChooseResponses(const std::vector<std::string>& ids,
                                    const std::vector<double>& given,
                                    const std::vector<ResponseEstimateSummary>& estimates,
                                    const std::map<std::string, double>& installed,
                                    std::vector<std::string>* kept);

// A detections file was detected already: a camera whose header states no response (1) takes
// installed's for its id in session->response_gamma, which the new calibration carries; its
// corners were made without it (linear), which the caller says. Returns the ids changed.
std::vector<std::string> KeepInstalledResponses(const std::map<std::string, double>& installed,
                                                DetectionSession* session);

// recalibrate's line for a camera whose response was kept: from an image folder (detections
// empty) its images were detected with it; from a detections file its corners were not.
std::string KeptResponseLine(const std::string& id, double gamma, const std::string& detections);

}  // namespace mct::tools

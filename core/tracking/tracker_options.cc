// Validation of TrackerOptions: every threshold finite and in its meaningful range.
#include "core/tracking/tracker_options.h"

#include <cmath>

namespace mct {

bool TrackerOptions::Check(std::string* why) const {
  auto fail = [why](const char* message) {
    if (why) *why = message;
    return false;
  };
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!positive(loss_px)) return fail("loss_px must be positive");
  if (max_iterations < 1) return fail("max_iterations must be >= 1");
  if (!positive(rotation_tolerance_rad) || !positive(translation_tolerance_m))
    return fail("step tolerances must be positive");
  if (!(function_tolerance >= 0.0) || !std::isfinite(function_tolerance))
    return fail("function_tolerance must be >= 0");
  if (!(step_tolerance_sigma >= 0.0) || !std::isfinite(step_tolerance_sigma))
    return fail("step_tolerance_sigma must be >= 0");
  if (!positive(initial_damping)) return fail("initial_damping must be positive");
  if (!(max_jacobian_change >= 0.0) || !std::isfinite(max_jacobian_change))
    return fail("max_jacobian_change must be >= 0");
  if (!positive(outlier_px)) return fail("outlier_px must be positive");
  if (!(outlier_ratio >= 1.0) || !std::isfinite(outlier_ratio))
    return fail("outlier_ratio must be >= 1");
  if (max_outlier_rounds < 0) return fail("max_outlier_rounds must be >= 0");
  if (!positive(max_rms_px)) return fail("max_rms_px must be positive");
  if (min_markers < 1) return fail("min_markers must be >= 1");
  if (cold_start_detections < 1) return fail("cold_start_detections must be >= 1");
  if (!(tau_e >= 1.0) || !std::isfinite(tau_e)) return fail("tau_e must be >= 1");
  if (!(min_ambiguity_ratio >= 1.0) || !std::isfinite(min_ambiguity_ratio))
    return fail("min_ambiguity_ratio must be >= 1");
  if (max_refined_candidates < 1) return fail("max_refined_candidates must be >= 1");
  if (lost_after_frames < 1) return fail("lost_after_frames must be >= 1");
  if (max_prediction_gap_ns < 0) return fail("max_prediction_gap_ns must be >= 0");
  if (!(velocity_restart_factor >= 0.0) || !std::isfinite(velocity_restart_factor) ||
      !(velocity_restart_min_deg >= 0.0) || !std::isfinite(velocity_restart_min_deg) ||
      !(velocity_restart_min_m >= 0.0) || !std::isfinite(velocity_restart_min_m))
    return fail("velocity_restart_factor and its floors must be >= 0");
  if (max_ambiguous_bridge_ns < 0) return fail("max_ambiguous_bridge_ns must be >= 0");
  if (!std::isfinite(prediction_margin_px)) return fail("prediction_margin_px must be finite");
  if (!(prediction_min_facing_cos >= -1.0 && prediction_min_facing_cos <= 1.0))
    return fail("prediction_min_facing_cos must be in [-1, 1]");
  if (!heal.Check(why)) return false;
  return bump_detector.Check(why);
}

}  // namespace mct

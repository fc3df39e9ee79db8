// CertificateJson and PrintCertificate (tools/certificate_output.h).
#include "tools/certificate_output.h"

#include <cstdio>

namespace mct::tools {
namespace {

nlohmann::ordered_json EntriesJson(const std::vector<CertificateEntry>& entries) {
  auto a = nlohmann::ordered_json::array();
  for (const auto& e : entries)
    a.push_back({{"id", e.id},
                 {"fit_observations", e.fit_observations},
                 {"fit_rms_px", e.fit_rms_px},
                 {"noise_px", e.noise_px},
                 {"image_rms_px", e.image_rms_px},
                 {"held_out_observations", e.held_out_observations},
                 {"held_out_fit_rms_px", e.held_out_fit_rms_px},
                 {"held_out_rms_px", e.held_out_rms_px},
                 {"held_out_ratio", e.held_out_ratio},
                 {"held_out_fit_rms_m", e.held_out_fit_rms_m},
                 {"held_out_rms_m", e.held_out_rms_m},
                 {"co_visible_images", e.co_visible_images}});
  return a;
}

}  // namespace

nlohmann::ordered_json CertificateJson(const Certificate& c) {
  nlohmann::ordered_json j;
  j["verdict"] = VerdictName(c.verdict);
  j["reasons"] = c.reasons;
  j["record_next"] = c.record_next;
  j["noise_px"] = c.noise_px;
  j["noise_detections"] = c.noise_detections;
  j["final_rms_px"] = c.final_rms_px;
  j["judged_noise_px"] = c.judged_noise_px;
  j["rms_over_noise"] = c.rms_over_noise;
  j["image_rms_px"] = c.image_rms_px;
  j["frames_total"] = c.frames_total;
  j["frames_with_detections"] = c.frames_with_detections;
  j["frames_posed"] = c.frames_posed;
  j["posed_fraction"] = c.posed_fraction;
  j["frames_dropped"] = c.frames_dropped;
  j["frames_flipped"] = c.frames_flipped;
  j["basin_detections"] = c.basin_detections;
  j["basin_for"] = c.basin_for;
  j["basin_against"] = c.basin_against;
  j["held_out"] = {{"done", c.held_out_done},
                   {"note", c.held_out_note},
                   {"blocks", c.held_out_blocks},
                   {"frames", c.held_out_frames},
                   {"frames_posed", c.held_out_frames_posed},
                   {"rms_px", c.held_out_rms_px}};
  j["cameras"] = EntriesJson(c.cameras);
  j["markers"] = EntriesJson(c.markers);
  return j;
}

void PrintCertificate(const Certificate& c) {
  std::printf("certificate: %s\n", VerdictName(c.verdict));
  char floor[64] = "";
  if (c.judged_noise_px > c.noise_px)
    std::snprintf(floor, sizeof(floor), " its floor %.3f px", c.judged_noise_px);
  std::printf(
      "  corner noise %.3f px (from %d detections' own fits), final RMS %.3f px = %.2fx%s\n",
      c.noise_px, c.noise_detections, c.final_rms_px, c.rms_over_noise, floor);
  std::printf("  each camera image posed alone against the marker map: %.3f px\n", c.image_rms_px);
  std::printf(
      "  frame sets posed %d of %d with detections (%.1f %%), %d dropped, %d re-solved "
      "(IPPE flip)\n",
      c.frames_posed, c.frames_with_detections, 100.0 * c.posed_fraction, c.frames_dropped,
      c.frames_flipped);
  std::printf(
      "  detections whose own fits decisively prefer the solution's IPPE basin: %d, another: %d "
      "(of %d)\n",
      c.basin_for, c.basin_against, c.basin_detections);
  if (c.held_out_done) {
    std::printf("  held out: %d blocks, %d frame sets (%d posed), RMS %.3f px\n", c.held_out_blocks,
                c.held_out_frames, c.held_out_frames_posed, c.held_out_rms_px);
  } else {
    std::printf("  held out: not done (%s)\n", c.held_out_note.c_str());
  }
  std::printf("  %-12s %8s %8s %8s %8s %8s %8s %8s %8s\n", "camera", "noise", "fit_rms", "alone",
              "held_obs", "ho_fit", "held_rms", "ratio", "held_mm");
  for (const auto& e : c.cameras)
    std::printf("  %-12s %8.3f %8.3f %8.3f %8d %8.3f %8.3f %8.2f %8.3f\n", e.id.c_str(), e.noise_px,
                e.fit_rms_px, e.image_rms_px, e.held_out_observations, e.held_out_fit_rms_px,
                e.held_out_rms_px, e.held_out_ratio, 1e3 * e.held_out_rms_m);
  for (const auto& r : c.reasons) std::printf("  %s\n", r.c_str());
  for (const auto& n : c.record_next) std::printf("  record next: %s\n", n.c_str());
}

}  // namespace mct::tools

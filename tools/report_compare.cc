#include "tools/report_compare.h"

namespace mct::tools {

FrameChange ToFrameChange(const AlignedItem& a) {
  FrameChange c;
  c.id = a.id;
  c.written_translation_m = a.written_translation_m;
  c.written_rotation_rad = a.written_rotation_rad;
  c.aligned_translation_m = a.aligned_translation_m;
  c.aligned_rotation_rad = a.aligned_rotation_rad;
  c.in_alignment = a.agrees;
  return c;
}

FramesComparison CompareFrames(const NamedPoses& previous, const NamedPoses& current,
                               const FrameAlignmentOptions& options) {
  const FrameAlignment a = AlignFrames(previous, current, options);
  FramesComparison out;
  for (const auto& item : a.items) out.items.push_back(ToFrameChange(item));
  out.only_previous = a.only_previous;
  out.only_current = a.only_current;
  out.current_from_previous = a.current_from_previous;
  out.lever_m = a.lever_m;
  out.consensus = a.consensus;
  return out;
}

CalibrationComparison CompareCalibrations(const Calibration& previous, const Calibration& current,
                                          const FrameAlignmentOptions& cameras,
                                          const FrameAlignmentOptions& markers) {
  CalibrationComparison out;
  NamedPoses pc, cc;
  for (const auto& c : previous.cameras) pc.emplace_back(c.camera.id, c.rig_from_camera);
  for (const auto& c : current.cameras) cc.emplace_back(c.camera.id, c.rig_from_camera);
  out.cameras = CompareFrames(pc, cc, cameras);
  for (const auto& c : current.cameras) {
    const int i = previous.CameraIndex(c.camera.id);
    if (i < 0) continue;
    const Camera& p = previous.cameras[i].camera;
    out.intrinsics.push_back({c.camera.id, p.model == c.camera.model, c.camera.fx() - p.fx(),
                              c.camera.fy() - p.fy(), c.camera.cx() - p.cx(),
                              c.camera.cy() - p.cy()});
  }
  for (const auto& o : current.objects) {
    for (const auto& po : previous.objects) {
      if (po.id != o.id) continue;
      NamedPoses pm, cm;
      for (const auto& m : po.markers) pm.emplace_back(std::to_string(m.id), m.object_from_marker);
      for (const auto& m : o.markers) cm.emplace_back(std::to_string(m.id), m.object_from_marker);
      out.objects.emplace_back(o.id, CompareFrames(pm, cm, markers));
    }
  }
  return out;
}

}  // namespace mct::tools

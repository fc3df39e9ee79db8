// Accuracy table in the shape of the paper's Table 1: for each circle radius, render the paper
// replica, detect, recalibrate and compare with ground truth (rigid alignment, no scale); then the
// same for every 3-of-5 camera subset. Usage: bench_accuracy [frames=300] [seeds=2]
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

#include "capture/sim/renderer.h"
#include "capture/sim/scene.h"
#include "core/evaluation/evaluation.h"
#include "core/mapping/mapper.h"
#include "core/markers/detector.h"

namespace {

using namespace mct;

// Renders every camera of every frame and detects the markers (2 threads).
DetectionSession RenderAndDetect(const sim::Scene& scene) {
  const sim::Renderer renderer(scene);
  DetectionSession s;
  s.dictionary = scene.dictionary;
  s.marker_size = scene.objects[0].object.markers[0].size;
  for (const auto& o : scene.objects)
    for (const auto& m : o.object.markers)
      if (m.size != s.marker_size) s.marker_sizes[m.id] = m.size;
  for (const auto& c : scene.cameras) s.cameras.push_back(c.camera);
  s.frames.resize(scene.num_frames);
  auto work = [&](int first) {
    MarkerDetectorOptions o;
    o.dictionary = scene.dictionary;
    auto det = MarkerDetector::Create(o);
    for (int f = first; f < scene.num_frames; f += 2) {
      s.frames[f].frame = f;
      s.frames[f].t_ns = scene.FrameTimeNs(f);
      for (size_t c = 0; c < scene.cameras.size(); ++c)
        s.frames[f].cameras.push_back((*det)->Detect(renderer.Render(static_cast<int>(c), f).image,
                                                     &scene.cameras[c].camera));
    }
  };
  std::thread t0(work, 0), t1(work, 1);
  t0.join();
  t1.join();
  return s;
}

// Keeps the cameras in `keep` (the first of them becomes the reference camera).
DetectionSession Subset(const DetectionSession& s, const std::vector<int>& keep) {
  DetectionSession out = s;
  out.cameras.clear();
  for (int k : keep) out.cameras.push_back(s.cameras[k]);
  for (size_t f = 0; f < s.frames.size(); ++f) {
    out.frames[f].cameras.clear();
    for (int k : keep) out.frames[f].cameras.push_back(s.frames[f].cameras[k]);
  }
  return out;
}

Calibration SubsetTruth(const Calibration& truth, const std::vector<int>& keep) {
  Calibration out = truth;
  out.cameras.clear();
  for (int k : keep) out.cameras.push_back(truth.cameras[k]);
  return out;
}

struct Row {
  double obj_rot = 0, obj_t = 0, cam_t = 0, config = 0, scale = 0, worst_rot = 0;
  int runs = 0, failed = 0;
  void Add(const AccuracySummary& a) {
    obj_rot += a.object_rotation_deg;
    obj_t += a.object_translation_mm;
    cam_t += a.camera_translation_mm;
    config += a.configuration_mm;
    scale += a.scale_error;
    worst_rot = std::max(worst_rot, a.object_rotation_max_deg);
    ++runs;
  }
};

// Runs with a frame rotated more than this (deg) are named on stderr (flipped-frame hunting).
constexpr double kReportFrameDeg = 5.0;

}  // namespace

int main(int argc, char** argv) {
  const int frames = argc > 1 ? std::atoi(argv[1]) : 300;
  const int seeds = argc > 2 ? std::atoi(argv[2]) : 2;
  const std::vector<std::string> radii = {"0.7", "0.9", "1.1", "1.3"};
  std::vector<Row> full(radii.size()), sub3(radii.size());
  for (size_t r = 0; r < radii.size(); ++r) {
    for (int seed = 1; seed <= seeds; ++seed) {
      auto scene = sim::MakePreset("paper-r" + radii[r], seed);
      if (!scene.ok()) {
        std::fprintf(stderr, "%s\n", scene.error().message.c_str());
        return 1;
      }
      scene->num_frames = frames;
      const DetectionSession session = RenderAndDetect(*scene);
      const Calibration truth = scene->GroundTruthCalibration();
      const auto truth_rows = scene->GroundTruthTrajectory();
      MapperOptions mo;
      mo.seed = seed;
      auto res = RunMapper(session, mo);
      auto acc = res.ok() ? EvaluateAccuracy(res->calibration, res->trajectory, truth, truth_rows)
                          : Result<AccuracySummary>(res.error());
      if (acc.ok())
        full[r].Add(*acc);
      else
        ++full[r].failed;
      for (int a = 0; a < 5; ++a)
        for (int b = a + 1; b < 5; ++b)
          for (int c = b + 1; c < 5; ++c) {
            const std::vector<int> keep = {a, b, c};
            auto rs = RunMapper(Subset(session, keep), mo);
            auto as = rs.ok() ? EvaluateAccuracy(rs->calibration, rs->trajectory,
                                                 SubsetTruth(truth, keep), truth_rows)
                              : Result<AccuracySummary>(rs.error());
            if (as.ok() && as->object_rotation_max_deg > kReportFrameDeg)
              std::fprintf(stderr, "radius %s seed %d cameras %d%d%d: a frame %.2f deg off\n",
                           radii[r].c_str(), seed, a, b, c, as->object_rotation_max_deg);
            if (as.ok())
              sub3[r].Add(*as);
            else
              ++sub3[r].failed;
          }
      std::fprintf(stderr, "radius %s seed %d done\n", radii[r].c_str(), seed);
    }
  }
  auto print = [&](const char* title, const std::vector<Row>& rows) {
    std::printf("\n%s (%d frame sets, mean over runs)\n\n", title, frames);
    std::printf("| Camera circle radius (m) |");
    for (const auto& r : radii) std::printf(" %s |", r.c_str());
    std::printf("\n|---|");
    for (size_t i = 0; i < radii.size(); ++i) std::printf("---|");
    std::printf("\n");
    auto line = [&](const char* name, auto get) {
      std::printf("| %s |", name);
      for (const auto& row : rows) std::printf(" %.3f |", row.runs ? get(row) / row.runs : -1.0);
      std::printf("\n");
    };
    line("Object rotation error (deg)", [](const Row& x) { return x.obj_rot; });
    line("Object translation error (mm)", [](const Row& x) { return x.obj_t; });
    line("Camera translation error (mm)", [](const Row& x) { return x.cam_t; });
    line("Object configuration error (mm)", [](const Row& x) { return x.config; });
    line("Scale error (%)", [](const Row& x) { return x.scale * 100.0; });
    std::printf("| Worst single-frame rotation error (deg) |");
    for (const auto& row : rows) std::printf(" %.3f |", row.worst_rot);
    std::printf("\n| Runs (failed) |");
    for (const auto& row : rows) std::printf(" %d (%d) |", row.runs, row.failed);
    std::printf("\n");
  };
  print("All 5 cameras", full);
  print("Every 3-of-5 camera subset", sub3);
  return 0;
}

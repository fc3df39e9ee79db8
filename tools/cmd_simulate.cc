// mctrack simulate: render a scene preset (or scene file) into layout A images, detect the
// markers in them (format B), and write the ground truth in the calibration/trajectory formats.
#include <atomic>
#include <filesystem>
#include <mutex>
#include <optional>
#include <random>
#include <set>
#include <thread>

#include "capture/imageio/image_io.h"
#include "capture/sim/renderer.h"
#include "capture/sim/scene.h"
#include "config/atomic_file.h"
#include "config/calibration_io.h"
#include "config/detections_io.h"
#include "config/image_folder.h"
#include "config/output_set.h"
#include "core/markers/detector.h"
#include "tools/common.h"

namespace fs = std::filesystem;

namespace mct::tools {
namespace {

struct SimulateArgs {
  std::string preset;
  std::string scene_file;
  std::string out;
  std::optional<int> frames;  // unset: the scene's
  uint64_t seed = 1;
  // Given on the command line (a flag that does not apply is an error, not ignored).
  bool seed_given = false, corner_noise_given = false, max_view_angle_given = false;
  std::string corners = "detected";
  double corner_noise = 0.2;
  double max_view_angle_deg = 75.0;
  bool images = true;
  int threads = 0;
  bool overwrite = false;
};

// Per frame: every camera's detections, and how many cameras / markers truly see the object.
struct FrameOutput {
  FrameSet set;
  int gt_cameras = 0;
  int gt_markers = 0;
};

Status RunFrames(const sim::Scene& scene, const SimulateArgs& a, std::vector<FrameOutput>* out) {
  const sim::Renderer renderer(scene);
  MarkerDetectorOptions dopt;
  dopt.dictionary = scene.dictionary;
  const int n = scene.num_frames, ncam = static_cast<int>(scene.cameras.size());
  out->assign(n, {});
  std::atomic<int> next{0}, done{0};
  std::mutex error_mutex;
  std::string first_error;
  Progress progress("simulate", n);
  auto worker = [&]() {
    // No exception leaves the thread: a failure is recorded and stops the others.
    try {
      auto detector = MarkerDetector::Create(dopt);
      if (!detector.ok()) throw std::runtime_error(detector.error().message);
      for (int f; (f = next.fetch_add(1)) < n;) {
        FrameOutput& fo = (*out)[f];
        fo.set.frame = f;
        fo.set.t_ns = scene.FrameTimeNs(f);
        fo.set.cameras.resize(ncam);
        std::mt19937_64 rng(a.seed * 1000003ULL + f);
        std::normal_distribution<double> noise(0.0, a.corner_noise);
        std::set<int> ids;  // distinct markers seen by any camera
        for (int c = 0; c < ncam; ++c) {
          std::vector<MarkerObservation> visible;
          if (a.corners == "exact") {
            // Exact mode stands in for a detector: markers seen at grazing angles, which no
            // detector finds, are left out.
            std::vector<double> angle;
            const auto all = renderer.VisibleCorners(c, f, &angle);
            for (size_t k = 0; k < all.size(); ++k)
              if (angle[k] < a.max_view_angle_deg) visible.push_back(all[k]);
            fo.set.cameras[c] = visible;
            for (auto& m : fo.set.cameras[c])
              for (auto& p : m.corners) p += Eigen::Vector2d(noise(rng), noise(rng));
          } else {
            sim::RenderedView view = renderer.Render(c, f);
            visible = view.visible;
            fo.set.cameras[c] = (*detector)->Detect(view.image, &scene.cameras[c].camera);
            if (a.images) {
              const fs::path p =
                  fs::path(a.out) / "images" / std::to_string(c) / (std::to_string(f) + ".png");
              if (auto st = imageio::WriteImage(p.string(), view.image); !st.ok())
                throw std::runtime_error(st.error().message);
            }
          }
          if (!visible.empty()) ++fo.gt_cameras;
          for (const auto& m : visible) ids.insert(m.id);
        }
        fo.gt_markers = static_cast<int>(ids.size());
        const int d = ++done;
        if (d % 8 == 0 || d == n) {
          std::lock_guard<std::mutex> lock(error_mutex);
          progress.Update(d);
        }
      }
    } catch (const std::exception& e) {
      std::lock_guard<std::mutex> lock(error_mutex);
      if (first_error.empty()) first_error = e.what();
      next = n;
    }
  };
  RunOnThreads(a.threads, worker);
  if (!first_error.empty()) return MakeError(first_error);
  progress.Done();
  return OkStatus();
}

int Simulate(const SimulateArgs& a) {
  const std::string cmd = "simulate";
  if (a.preset.empty() == a.scene_file.empty())
    return Fail(cmd, "give exactly one of --preset or --scene");
  if (a.corners != "detected" && a.corners != "exact")
    return Fail(cmd, "--corners must be 'detected' or 'exact'");
  if (a.corners != "exact" && (a.corner_noise_given || a.max_view_angle_given))
    return Fail(cmd, std::string(a.corner_noise_given ? "--corner-noise" : "--max-view-angle") +
                         " applies to --corners exact only (detected corners come from images)");
  if (a.frames && *a.frames < 1) return Fail(cmd, "--frames must be >= 1");
  auto scene_r =
      a.preset.empty() ? sim::ReadScene(a.scene_file) : sim::MakePreset(a.preset, a.seed);
  if (!scene_r.ok()) return Fail(cmd, scene_r.error().message);
  sim::Scene scene = std::move(scene_r.value());
  if (a.frames) scene.num_frames = *a.frames;
  if (!a.preset.empty() || a.seed_given) scene.seed = a.seed;  // --seed also overrides a file's

  // Everything goes into the staging directory of the output set, published whole at the end.
  auto set = OutputSet::Begin(a.out, a.overwrite);
  if (!set.ok()) return Fail(cmd, set.error().message);
  const auto fail = [&](const Error& e) { return Fail(cmd, (*set)->Explain(e)); };
  std::error_code ec;
  const fs::path out((*set)->staging());
  fs::create_directories(out / "gt", ec);
  if (ec) return fail(MakeError("cannot create " + (out / "gt").string() + ": " + ec.message()));
  const bool write_images = a.images && a.corners == "detected";
  if (write_images) {
    for (size_t c = 0; c < scene.cameras.size(); ++c) {
      const fs::path dir = out / "images" / std::to_string(c);
      fs::create_directories(dir, ec);
      if (ec) return fail(MakeError("cannot create " + dir.string() + ": " + ec.message()));
      if (auto s = WriteCalibXml((dir / "calib.xml").string(), scene.cameras[c].camera); !s.ok())
        return fail(s.error());
    }
  }
  if (auto s = sim::WriteScene((out / "scene.yaml").string(), scene); !s.ok())
    return fail(s.error());

  std::vector<FrameOutput> frames;
  SimulateArgs run = a;
  run.images = write_images;
  run.out = out.string();
  if (auto s = RunFrames(scene, run, &frames); !s.ok()) return fail(s.error());

  DetectionSession session;
  session.dictionary = scene.dictionary;
  session.marker_size = scene.objects.at(0).object.markers.at(0).size;
  for (const auto& o : scene.objects)
    for (const auto& m : o.object.markers)
      if (m.size != session.marker_size) session.marker_sizes[m.id] = m.size;
  for (const auto& c : scene.cameras) session.cameras.push_back(c.camera);
  std::vector<TrajectoryRow> truth;
  std::string timestamps = "frame,t_ns\n";
  for (auto& fo : frames) {
    timestamps += std::to_string(fo.set.frame) + "," + std::to_string(fo.set.t_ns) + "\n";
    for (size_t oi = 0; oi < scene.objects.size(); ++oi) {
      TrajectoryRow r;
      r.frame = fo.set.frame;
      r.t_ns = fo.set.t_ns;
      r.object = scene.objects[oi].object.id;
      r.rig_from_object = scene.GroundTruthRigFromObject(static_cast<int>(oi), r.frame);
      r.cameras = fo.gt_cameras;
      r.markers = fo.gt_markers;
      truth.push_back(r);
    }
    session.frames.push_back(std::move(fo.set));
  }
  if (write_images)
    if (auto s = WriteFileAtomic((out / "images" / "timestamps.csv").string(), timestamps); !s.ok())
      return fail(s.error());
  if (auto s = WriteDetections((out / "detections.jsonl").string(), session); !s.ok())
    return fail(s.error());
  if (auto s = WriteCalibration((out / "gt" / "calibration.yaml").string(),
                                scene.GroundTruthCalibration());
      !s.ok())
    return fail(s.error());
  if (auto s = WriteTrajectory((out / "gt" / "trajectory.csv").string(), truth); !s.ok())
    return fail(s.error());
  if (auto s = (*set)->Commit(); !s.ok()) return fail(s.error());
  std::printf("simulated %d frame sets of %zu cameras (%s) into %s%s\n", scene.num_frames,
              scene.cameras.size(), scene.name.c_str(), a.out.c_str(),
              (*set)->backup().empty() ? "" : (" (previous: " + (*set)->backup() + ")").c_str());
  return 0;
}

}  // namespace

void RegisterSimulate(CLI::App& app, int* exit_code) {
  auto a = std::make_shared<SimulateArgs>();
  CLI::App* sub = app.add_subcommand(
      "simulate",
      "Render a simulated multi-camera session. Writes OUT/images/<cam>/{calib.xml,<n>.png} "
      "(layout A), OUT/detections.jsonl (format B), OUT/gt/{calibration.yaml,trajectory.csv} "
      "(ground truth) and OUT/scene.yaml, as one set: OUT appears whole or not at all. An existing "
      "OUT is kept unless --overwrite.");
  sub->add_option(
      "--preset", a->preset, "Scene preset: " + [] {
        std::string s;
        for (const auto& n : sim::PresetNames()) s += (s.empty() ? "" : ", ") + n;
        return s;
      }());
  sub->add_option("--scene", a->scene_file, "Scene file (YAML) instead of a preset");
  sub->add_option("--out", a->out, "Output directory")->required();
  sub->add_flag(kOverwriteFlag, a->overwrite, kOverwriteHelp);
  sub->add_option("--frames", a->frames, "Number of frame sets (default: the scene's)");
  auto* seed = sub->add_option("--seed", a->seed,
                               "Random seed of the preset, noise and rendering (overrides a "
                               "scene file's seed)")
                   ->capture_default_str();
  sub->add_option("--corners", a->corners,
                  "'detected': render images and detect markers in them; 'exact': no images, "
                  "exact projected corners plus Gaussian noise (fast, for large benchmarks)")
      ->capture_default_str();
  auto* noise =
      sub->add_option("--corner-noise", a->corner_noise, "Noise sigma in px for --corners exact")
          ->capture_default_str();
  auto* angle =
      sub->add_option("--max-view-angle", a->max_view_angle_deg,
                      "For --corners exact: leave out markers seen more obliquely than this, deg")
          ->capture_default_str();
  sub->add_flag("!--no-images", a->images, "Do not write the PNG images (detections only)");
  sub->add_option("--threads", a->threads, "Worker threads (default: all cores)");
  sub->callback([a, exit_code, seed, noise, angle] {
    a->seed_given = seed->count() > 0;
    a->corner_noise_given = noise->count() > 0;
    a->max_view_angle_given = angle->count() > 0;
    *exit_code = Simulate(*a);
  });
}

}  // namespace mct::tools

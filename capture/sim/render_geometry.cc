// Per-view marker geometry, visibility and supersampled drawing (see renderer.cc for the maths).
#include "capture/sim/render_geometry.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

#include <Eigen/LU>

namespace mct::sim {
namespace {

constexpr double kMinDepth = 1e-3;      // m; nearer than this counts as behind the camera
constexpr double kOcclusionEps = 1e-6;  // m; coplanar neighbours do not occlude each other
constexpr int kBoundarySamples = 16;    // per side, for the distorted bounding box

// Ray (x, y, 1) -> (a, b) on the candidate's plane and inverse depth; false if it misses the
// marker (plus quiet zone) or hits behind the camera.
bool HitPlane(const Candidate& c, const Eigen::Vector3d& ray, double* inv_depth) {
  const Eigen::Vector3d q = c.plane_from_ray * ray;
  if (!(q.z() > 0.0)) return false;
  const double a = q.x() / q.z(), b = q.y() / q.z();
  *inv_depth = q.z();
  return std::abs(a) <= c.quiet_half && std::abs(b) <= c.quiet_half;
}

// Fills the homography and bounding box; false if some part is behind the camera.
bool Prepare(const Camera& cam, Candidate* c) {
  const Eigen::Matrix3d R = c->camera_from_marker.rotation.toRotationMatrix();
  Eigen::Matrix3d H;
  H << R.col(0), R.col(1), c->camera_from_marker.translation;
  c->plane_from_ray = H.inverse();
  double umin = 1e18, vmin = 1e18, umax = -1e18, vmax = -1e18;
  const double h = c->quiet_half;
  const Eigen::Vector2d corner[5] = {{-h, h}, {h, h}, {h, -h}, {-h, -h}, {-h, h}};
  for (int side = 0; side < 4; ++side) {
    for (int k = 0; k < kBoundarySamples; ++k) {
      const double f = static_cast<double>(k) / kBoundarySamples;
      const Eigen::Vector2d ab = (1.0 - f) * corner[side] + f * corner[side + 1];
      const Eigen::Vector3d p = c->camera_from_marker * Eigen::Vector3d(ab.x(), ab.y(), 0.0);
      Eigen::Vector2d uv;
      if (p.z() < kMinDepth || !Project(cam, p, &uv)) return false;
      umin = std::min(umin, uv.x()), umax = std::max(umax, uv.x());
      vmin = std::min(vmin, uv.y()), vmax = std::max(vmax, uv.y());
    }
  }
  c->x0 = std::max(0, static_cast<int>(std::floor(umin)) - 1);
  c->y0 = std::max(0, static_cast<int>(std::floor(vmin)) - 1);
  c->x1 = std::min(cam.width - 1, static_cast<int>(std::ceil(umax)) + 1);
  c->y1 = std::min(cam.height - 1, static_cast<int>(std::ceil(vmax)) + 1);
  return true;
}

bool Occluded(const Eigen::Vector3d& p, size_t self, const std::vector<Candidate>& cands) {
  const Eigen::Vector3d ray = p / p.z();
  for (size_t j = 0; j < cands.size(); ++j) {
    double inv_depth;
    if (j != self && HitPlane(cands[j], ray, &inv_depth) && 1.0 / inv_depth < p.z() - kOcclusionEps)
      return true;
  }
  return false;
}

}  // namespace

RayGrid MakeRayGrid(const Camera& cam) {
  RayGrid g;
  g.width = cam.width;
  g.height = cam.height;
  g.xy.resize(static_cast<size_t>(cam.width + 1) * (cam.height + 1));
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int v = 0; v <= cam.height; ++v)
    for (int u = 0; u <= cam.width; ++u) {
      Eigen::Vector2d xy;
      const bool ok = Unproject(cam, Eigen::Vector2d(u - 0.5, v - 0.5), &xy);
      g.xy[static_cast<size_t>(v) * (cam.width + 1) + u] =
          ok ? xy.cast<float>() : Eigen::Vector2f(nan, nan);
    }
  return g;
}

std::vector<Candidate> ViewCandidates(const Scene& scene, int camera_index, int frame,
                                      int64_t time_offset_ns) {
  const CalibratedCamera& cc = scene.cameras[camera_index];
  const Rigid3d camera_from_rig = cc.rig_from_camera.Inverse();
  const double t = scene.FrameTimeS(frame) + time_offset_ns * 1e-9;
  std::vector<Candidate> out;
  for (size_t o = 0; o < scene.objects.size(); ++o) {
    const SimObject& so = scene.objects[o];
    const Rigid3d camera_from_object = camera_from_rig * so.trajectory.RigFromObject(t);
    for (size_t m = 0; m < so.object.markers.size(); ++m) {
      const MarkerPlacement& mp = so.object.markers[m];
      Candidate c;
      c.object = static_cast<int>(o);
      c.marker = static_cast<int>(m);
      c.id = mp.id;
      c.size = mp.size;
      c.quiet_half = mp.size * (0.5 + scene.render.margin);
      c.camera_from_marker = camera_from_object * mp.object_from_marker;
      const Eigen::Vector3d normal = c.camera_from_marker.rotation * Eigen::Vector3d::UnitZ();
      if (!(normal.dot(c.camera_from_marker.translation) < 0.0)) continue;  // back face
      if (!Prepare(cc.camera, &c)) continue;  // (partly) behind the camera
      out.push_back(c);
    }
  }
  return out;
}

std::vector<MarkerObservation> SelectVisible(const Camera& cam, const std::vector<Candidate>& cands,
                                             std::vector<double>* view_angle_deg) {
  std::vector<MarkerObservation> out;
  if (view_angle_deg) view_angle_deg->clear();
  for (size_t i = 0; i < cands.size(); ++i) {
    const Candidate& c = cands[i];
    MarkerObservation obs;
    obs.id = c.id;
    bool ok = true;
    const auto corners = MarkerCorners(c.size);
    for (int k = 0; k < 4 && ok; ++k) {
      const Eigen::Vector3d p = c.camera_from_marker * corners[k];
      ok = ProjectPoint(cam.model, cam.params.data(), p.data(), obs.corners[k].data()) &&
           obs.corners[k].x() >= 2.0 && obs.corners[k].x() <= cam.width - 3.0 &&
           obs.corners[k].y() >= 2.0 && obs.corners[k].y() <= cam.height - 3.0 &&
           !Occluded(p, i, cands);
    }
    if (!ok || Occluded(c.camera_from_marker.translation, i, cands)) continue;
    out.push_back(obs);
    if (view_angle_deg) {
      const Eigen::Vector3d n = c.camera_from_marker.rotation * Eigen::Vector3d::UnitZ();
      const Eigen::Vector3d to_cam = -c.camera_from_marker.translation.normalized();
      view_angle_deg->push_back(std::acos(std::clamp(n.dot(to_cam), -1.0, 1.0)) * 180.0 / M_PI);
    }
  }
  return out;
}

namespace {

struct PixelContext {
  const Candidate* cand[16];
  const MarkerBitmap* bits[16];
  // q(wx, wy) = A + wx B + wy C + wx wy D: H^-1 applied to the bilinear ray inside the pixel.
  Eigen::Vector3f A[16], B[16], C[16], D[16];
  int n = 0;
};

// Sub-sample offsets in the pixel: an S x S grid sheared into an N-rooks pattern, so all S^2
// samples have distinct x and distinct y and axis-aligned edges are resolved to 1 / S^2 px.
struct SamplePattern {
  std::vector<Eigen::Vector2f> w;
  explicit SamplePattern(int S) {
    for (int sy = 0; sy < S; ++sy)
      for (int sx = 0; sx < S; ++sx)
        w.emplace_back((sx * S + sy + 0.5f) / (S * S), (sy * S + sx + 0.5f) / (S * S));
  }
};

// Area-averaged value of one pixel: the nearest marker (or background) per sub-sample.
float ShadePixel(const PixelContext& px, const SamplePattern& pattern, float background,
                 float black, float white) {
  float sum = 0.0f;
  for (const Eigen::Vector2f& w : pattern.w) {
    float best_inv_depth = 0.0f, value = background;
    for (int k = 0; k < px.n; ++k) {
      const Eigen::Vector3f q = px.A[k] + w.x() * px.B[k] + w.y() * (px.C[k] + w.x() * px.D[k]);
      if (!(q.z() > best_inv_depth)) continue;  // behind the camera or farther than the best
      const float a = q.x() / q.z(), b = q.y() / q.z();
      const float qh = static_cast<float>(px.cand[k]->quiet_half);
      if (std::abs(a) > qh || std::abs(b) > qh) continue;
      best_inv_depth = q.z();
      const float half = static_cast<float>(0.5 * px.cand[k]->size);
      if (std::abs(a) >= half || std::abs(b) >= half) {
        value = white;
        continue;
      }
      const MarkerBitmap& bm = *px.bits[k];
      const float scale = bm.cells / (2.0f * half);
      const int col = std::clamp(static_cast<int>((a + half) * scale), 0, bm.cells - 1);
      const int row = std::clamp(static_cast<int>((half - b) * scale), 0, bm.cells - 1);
      value = bm.white[row * bm.cells + col] ? white : black;
    }
    sum += value;
  }
  return sum / static_cast<float>(pattern.w.size());
}

}  // namespace

void DrawMarkers(const RayGrid& rays, const std::vector<Candidate>& cands,
                 const std::vector<std::vector<MarkerBitmap>>& bits, const RenderOptions& opt,
                 cv::Mat* img) {
  assert(img->type() == CV_32F);
  const SamplePattern pattern(opt.supersample);
  const float black = static_cast<float>(opt.black), white = static_cast<float>(opt.white);
  std::vector<Eigen::Matrix3f> homs;
  for (const auto& c : cands) homs.push_back(c.plane_from_ray.cast<float>());
  auto covers = [](const Candidate& c, int u, int v) {
    return u >= c.x0 && u <= c.x1 && v >= c.y0 && v <= c.y1;
  };
  for (size_t i = 0; i < cands.size(); ++i) {
    const Candidate& c = cands[i];
    for (int v = c.y0; v <= c.y1; ++v) {
      float* row = img->ptr<float>(v);
      for (int u = c.x0; u <= c.x1; ++u) {
        // Each pixel is shaded once, by the first candidate whose box holds it, against all
        // candidates whose boxes hold it (so overlaps are z-buffered per sub-sample).
        bool first = true;
        for (size_t j = 0; j < i && first; ++j) first = !covers(cands[j], u, v);
        if (!first) continue;
        const Eigen::Vector2f r[4] = {rays.at(u, v), rays.at(u + 1, v), rays.at(u, v + 1),
                                      rays.at(u + 1, v + 1)};
        if (!(r[0].allFinite() && r[1].allFinite() && r[2].allFinite() && r[3].allFinite()))
          continue;
        PixelContext px;
        for (size_t j = i; j < cands.size() && px.n < 16; ++j) {
          if (!covers(cands[j], u, v)) continue;
          px.cand[px.n] = &cands[j];
          px.bits[px.n] = &bits[cands[j].object][cands[j].marker];
          Eigen::Vector3f q[4];
          for (int k = 0; k < 4; ++k) q[k] = homs[j] * Eigen::Vector3f(r[k].x(), r[k].y(), 1.0f);
          px.A[px.n] = q[0];
          px.B[px.n] = q[1] - q[0];
          px.C[px.n] = q[2] - q[0];
          px.D[px.n] = q[3] - q[2] - q[1] + q[0];
          ++px.n;
        }
        row[u] = ShadePixel(px, pattern, row[u], black, white);
      }
    }
  }
}

}  // namespace mct::sim

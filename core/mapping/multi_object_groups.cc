// Which markers belong to which object: the --objects list and, without it, groups of markers
// that move rigidly together (multi_object.h).
#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <numeric>
#include <set>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>

#include "core/base/median.h"
#include "core/geometry/calibration.h"
#include "core/geometry/camera.h"
#include "core/mapping/hypotheses.h"
#include "core/mapping/multi_object.h"
#include "core/mapping/parallel.h"

namespace mct {
namespace {

double Mad(const std::vector<double>& v) {
  const double m = Median(v);
  std::vector<double> dev;
  for (double x : v) dev.push_back(std::abs(x - m));
  return Median(dev);
}

Result<int> ParseId(const std::string& s, const std::string& token) {
  if (s.empty() || s.size() > 9 || !std::all_of(s.begin(), s.end(), ::isdigit))
    return MakeError("--objects: '" + token + "' is not a marker id or range a-b");
  return std::stoi(s);
}

int Find(std::vector<int>& parent, int i) {
  while (parent[i] != i) i = parent[i] = parent[parent[i]];
  return i;
}

Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

Eigen::Vector3d Log(const Eigen::Matrix3d& r) {
  const Eigen::AngleAxisd aa(r);
  return aa.angle() * aa.axis();
}

Eigen::Matrix3d Exp(const Eigen::Vector3d& w) {
  const double a = w.norm();
  if (a < 1e-15) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(a, w / a).toRotationMatrix();
}

// A detection's IPPE pose linearised at its corners: the 8x6 Jacobian of the projected corners
// w.r.t. (rotation on the right, in the marker frame; translation in the camera frame), and the
// squared residual of the corners under the pose.
struct Linearised {
  Eigen::Matrix<double, 6, 6> normal = Eigen::Matrix<double, 6, 6>::Zero();  // J^T J
  double rss_px2 = 0.0;
  bool ok = false;
};

Linearised Linearise(const Camera& camera, const mapping::Detection& d, int k) {
  Linearised out;
  const Rigid3d& t = d.camera_from_marker[k];
  const Eigen::Matrix3d r = t.rotation.toRotationMatrix();
  const auto corners = MarkerCorners(d.side);
  Eigen::Matrix<double, 8, 6> j;
  for (int i = 0; i < 4; ++i) {
    Eigen::Vector2d uv;
    Eigen::Matrix<double, 2, 3> d_uv;
    if (!ProjectWithJacobian(camera, t * corners[i], &uv, &d_uv)) return out;
    Eigen::Matrix<double, 3, 6> d_p;
    d_p.leftCols<3>() = -r * Skew(corners[i]);
    d_p.rightCols<3>().setIdentity();
    j.block<2, 6>(2 * i, 0) = d_uv * d_p;
    out.rss_px2 += (uv - d.corners[i]).squaredNorm();
  }
  out.normal = j.transpose() * j;
  out.ok = out.normal.allFinite();
  return out;
}

// Rotation covariance (3x3, marker frame) of a pose with normal matrix `normal` and corner noise
// sigma_px; false when the corners do not fix the pose.
bool RotationCovariance(const Eigen::Matrix<double, 6, 6>& normal, double sigma_px,
                        Eigen::Matrix3d* cov) {
  Eigen::LDLT<Eigen::Matrix<double, 6, 6>> ldlt(normal);
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive() ||
      ldlt.vectorD().minCoeff() <= 1e-12 * ldlt.vectorD().maxCoeff())
    return false;
  const Eigen::Matrix<double, 6, 6> c =
      sigma_px * sigma_px * ldlt.solve(Eigen::Matrix<double, 6, 6>::Identity());
  *cov = c.topLeftCorner<3, 3>();
  return cov->allFinite();
}

// One image's relative rotation of a pair (b in a's frame) and its information (inverse
// covariance, b's frame); one candidate per combination of the two markers' IPPE solutions.
struct RelativeRotation {
  Eigen::Matrix3d r;
  Eigen::Matrix3d information;
};
using RotationSample = std::vector<RelativeRotation>;

constexpr double kChi2Median3 = 2.3660;  // median of the chi-square distribution, 3 dof

// The squared Mahalanobis distance of the sample's closest candidate from `mean` (its delta).
double Closest(const RotationSample& s, const Eigen::Matrix3d& mean, const RelativeRotation** c,
               Eigen::Vector3d* delta) {
  double best = INFINITY;
  for (const RelativeRotation& r : s) {
    const Eigen::Vector3d d = Log(mean.transpose() * r.r);
    const double d2 = d.dot(r.information * d);
    if (d2 < best) best = d2, *c = &r, *delta = d;
  }
  return best;
}

// Squared Mahalanobis distances of the samples from their (information-weighted, robust) mean.
// Each image counts with the IPPE solutions closest to the mean: a near-frontal marker's
// mirrored solution can fit its corners better than the true one (hypotheses.h), and a rigid
// pair must not look loose for it.
std::vector<double> SquaredDistances(const std::vector<RotationSample>& s) {
  // Start at the medoid of (at most 40 of) the samples' first candidates by angle, then a few
  // weighted means on the samples within 4 sigma (a wrong solution must not drag the mean).
  const size_t step = std::max<size_t>(1, s.size() / 40);
  double best = INFINITY;
  Eigen::Matrix3d mean = s.front().front().r;
  for (size_t i = 0; i < s.size(); i += step) {
    std::vector<double> angles;
    for (size_t k = 0; k < s.size(); k += step) {
      double a = INFINITY;
      for (const RelativeRotation& r : s[k])
        a = std::min(a, Log(s[i].front().r.transpose() * r.r).norm());
      angles.push_back(a);
    }
    const double m = Median(angles);
    if (m < best) best = m, mean = s[i].front().r;
  }
  std::vector<double> d2(s.size());
  for (int iter = 0; iter < 5; ++iter) {
    Eigen::Matrix3d w = Eigen::Matrix3d::Zero();
    Eigen::Vector3d wd = Eigen::Vector3d::Zero();
    for (size_t k = 0; k < s.size(); ++k) {
      const RelativeRotation* c = nullptr;
      Eigen::Vector3d delta;
      d2[k] = Closest(s[k], mean, &c, &delta);
      if (d2[k] > 16.0) continue;
      w += c->information;
      wd += c->information * delta;
    }
    if (iter == 4 || w.determinant() <= 0.0) break;
    mean = mean * Exp(w.ldlt().solve(wd));
  }
  return d2;
}

// The median squared distance over the chi-square(3) median: ~1 when the relative rotation is
// constant within noise; -1 when no camera has min_images samples. Each camera's samples are
// compared with that camera's own mean: a camera's systematic error (wrong intrinsics, a corner
// bias) shifts the relative rotation it sees by a constant, which is not a motion (one camera's
// fy 20 % off made every pair of a rigid object look loose against the others' mean).
double RotationNoiseRatio(const std::map<int, std::vector<RotationSample>>& by_camera,
                          int min_images) {
  std::vector<double> d2;
  for (const auto& [camera, samples] : by_camera) {
    if (static_cast<int>(samples.size()) < min_images) continue;
    const std::vector<double> d = SquaredDistances(samples);
    d2.insert(d2.end(), d.begin(), d.end());
  }
  return d2.empty() ? -1.0 : Median(d2) / kChi2Median3;
}
}  // namespace

bool RigidityOptions::Check(std::string* why) const {
  auto fail = [why](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (min_pair_images < 2) return fail("min_pair_images must be >= 2");
  if (!(distance_mad_m > 0.0)) return fail("distance_mad_m must be > 0");
  if (!(depth_fraction >= 0.0)) return fail("depth_fraction must be >= 0");
  if (!(rotation_noise_factor >= 1.0)) return fail("rotation_noise_factor must be >= 1");
  if (!(min_corner_noise_px > 0.0)) return fail("min_corner_noise_px must be > 0");
  if (geometry_threads < 0) return fail("geometry_threads must be >= 0 (0: one per core)");
  return true;
}

Result<std::vector<ObjectMarkers>> ParseObjectMarkers(const std::string& text) {
  std::vector<ObjectMarkers> out;
  std::map<int, std::string> owner;
  size_t pos = 0;
  while (pos <= text.size()) {
    const size_t comma = std::min(text.find(',', pos), text.size());
    std::string token = text.substr(pos, comma - pos);
    pos = comma + 1;
    std::string range = token;
    if (const size_t colon = token.find(':'); colon != std::string::npos) {
      ObjectMarkers o;
      o.id = token.substr(0, colon);
      if (o.id.empty()) return MakeError("--objects: '" + token + "' has no object id");
      for (const auto& e : out)
        if (e.id == o.id) return MakeError("--objects: object " + o.id + " is listed twice");
      out.push_back(o);
      range = token.substr(colon + 1);
    } else if (out.empty()) {
      return MakeError("--objects: '" + token + "' comes before any 'id:' (e.g. tool1:0-7)");
    }
    const size_t dash = range.find('-');
    auto lo = ParseId(range.substr(0, dash), token);
    if (!lo.ok()) return lo.error();
    auto hi = dash == std::string::npos ? lo : ParseId(range.substr(dash + 1), token);
    if (!hi.ok()) return hi.error();
    if (*hi < *lo || *hi - *lo > 1000) return MakeError("--objects: bad range '" + token + "'");
    for (int id = *lo; id <= *hi; ++id) {
      auto [it, fresh] = owner.emplace(id, out.back().id);
      if (!fresh && it->second != out.back().id)
        return MakeError("--objects: marker " + std::to_string(id) + " is listed on both " +
                         it->second + " and " + out.back().id);
      if (fresh) out.back().markers.push_back(id);
    }
  }
  for (auto& o : out) {
    std::sort(o.markers.begin(), o.markers.end());
    if (o.markers.size() < 2)
      return MakeError("--objects: object " + o.id +
                       " lists fewer than 2 markers (one marker cannot define a rigid object's "
                       "map)");
  }
  return out;
}

Result<std::vector<PairRigidity>> MeasurePairRigidity(const DetectionSession& session,
                                                      const RigidityOptions& options,
                                                      double tau_e) {
  std::string why;
  if (!options.Check(&why)) return MakeError("rigidity options: " + why);
  std::map<std::string, int> skipped;
  auto hyps = mapping::BuildHypotheses(session, tau_e, &skipped, options.geometry_threads);
  if (!hyps.ok()) return hyps.error();
  return MeasurePairRigidity(session, *hyps, options);
}

Result<std::vector<PairRigidity>> MeasurePairRigidity(const DetectionSession& session,
                                                      const mapping::HypothesisSet& hyps,
                                                      const RigidityOptions& options) {
  std::string why;
  if (!options.Check(&why)) return MakeError("rigidity options: " + why);
  struct Samples {
    std::vector<double> distance, depth, angle;
    std::map<int, std::vector<RotationSample>> rotation;  // by camera
  };
  std::map<std::pair<int, int>, Samples> pairs;
  const auto& dets = hyps.detections;
  // Each detection alone on the threads (parallel.h), collected in detection order.
  const int threads = mapping::ResolveThreads(options.geometry_threads);
  const int num_dets = static_cast<int>(dets.size());
  std::vector<std::array<Linearised, 2>> lin(dets.size());
  mapping::ForEachIndex(num_dets, threads, [&](int i) {
    for (int k = 0; k < dets[i].num_solutions && k < 2; ++k)
      lin[i][k] = Linearise(session.cameras[dets[i].camera], dets[i], k);
  });
  // The corner noise from the IPPE residuals: 8 coordinates, 6 pose parameters, so the squared
  // residual over sigma^2 is chi-square with 2 dof (median 2 ln 2).
  std::vector<double> rss;
  for (size_t i = 0; i < dets.size(); ++i)
    if (dets[i].num_solutions > 0 && lin[i][0].ok) rss.push_back(lin[i][0].rss_px2);
  const double sigma_px =
      std::max(options.min_corner_noise_px, rss.empty() ? 0.0 : std::sqrt(Median(rss) / M_LN2 / 2));
  // Each detection's rotation covariance per IPPE solution (!ok: the corners do not fix it).
  std::vector<std::array<Eigen::Matrix3d, 2>> cov(dets.size());
  mapping::ForEachIndex(num_dets, threads, [&](int i) {
    for (int k = 0; k < 2; ++k)
      if (lin[i][k].ok && !RotationCovariance(lin[i][k].normal, sigma_px, &cov[i][k]))
        lin[i][k].ok = false;
  });
  // Detections are sorted by (frame, camera, marker): an image is a run of equal (frame, camera).
  for (size_t i = 0; i < dets.size(); ++i)
    for (size_t j = i + 1;
         j < dets.size() && dets[j].frame == dets[i].frame && dets[j].camera == dets[i].camera;
         ++j) {
      const Rigid3d& a = dets[i].camera_from_marker[0];
      const Rigid3d& b = dets[j].camera_from_marker[0];
      Samples& s = pairs[{dets[i].marker, dets[j].marker}];
      s.distance.push_back((a.translation - b.translation).norm());
      s.depth.push_back(0.5 * (a.translation.z() + b.translation.z()));
      if (dets[i].num_hypotheses == 1 && dets[j].num_hypotheses == 1)
        s.angle.push_back(RotationAngleBetween(a, b) * 180.0 / M_PI);
      RotationSample sample;
      for (int ka = 0; ka < 2; ++ka)
        for (int kb = 0; kb < 2; ++kb) {
          if (!lin[i][ka].ok || !lin[j][kb].ok) continue;
          // R_ab = R_a^T R_b; a's error exp(e_a) on the right of R_a enters as -R_ab^T e_a.
          RelativeRotation r;
          r.r = dets[i].camera_from_marker[ka].rotation.toRotationMatrix().transpose() *
                dets[j].camera_from_marker[kb].rotation.toRotationMatrix();
          r.information = (cov[j][kb] + r.r.transpose() * cov[i][ka] * r.r).inverse();
          if (r.information.allFinite()) sample.push_back(r);
        }
      if (!sample.empty()) s.rotation[dets[i].camera].push_back(std::move(sample));
    }
  // Each pair judged alone on the threads (one per chunk: up to 40 x 40 rotation logs), in the
  // map's order.
  std::vector<std::pair<std::pair<int, int>, const Samples*>> judged;
  for (const auto& [ab, s] : pairs)
    if (static_cast<int>(s.distance.size()) >= options.min_pair_images) judged.push_back({ab, &s});
  std::vector<PairRigidity> out(judged.size());
  mapping::ForEachIndex(
      static_cast<int>(judged.size()), threads,
      [&](int i) {
        const auto& [ab, samples] = judged[i];
        const Samples& s = *samples;
        PairRigidity& p = out[i];
        p.a = ab.first, p.b = ab.second;
        p.images = static_cast<int>(s.distance.size());
        p.distance_mad_m = Mad(s.distance);
        p.tolerance_m = options.distance_mad_m + options.depth_fraction * Median(s.depth);
        if (static_cast<int>(s.angle.size()) >= options.min_pair_images)
          p.rotation_mad_deg = Mad(s.angle);
        p.rotation_noise_ratio = RotationNoiseRatio(s.rotation, options.min_pair_images);
        p.rigid =
            p.distance_mad_m <= p.tolerance_m &&
            (p.rotation_noise_ratio < 0 || p.rotation_noise_ratio <= options.rotation_noise_factor);
      },
      /*chunk=*/1);
  return out;
}

namespace {

// Union-find over the markers of `pairs` (index: marker id -> element), joined by the rigid
// pairs, most clearly rigid first. Two groups are joined only when the rigid pairs between them
// have more images than the loose ones: one pair of two objects that happened to move alike
// for a while must not merge them, and one loose-looking pair of small markers seen together in
// a few images must not split an object that several rigid pairs with more images hold
// together (2 cm markers at 0.9 m, 8-11 px at 35-57 deg on adjacent faces, rendered: 3 of the
// 5 images of one camera 6-9 sigma off in rotation, or a distance MAD above the depth-fraction
// tolerance made for 4 cm markers; docs/benchmarks.md "Small markers from rendered images").
std::vector<int> JoinRigidPairs(const std::vector<PairRigidity>& pairs,
                                const std::map<int, int>& index) {
  std::vector<int> parent(index.size());
  std::iota(parent.begin(), parent.end(), 0);
  std::vector<const PairRigidity*> rigid;
  for (const auto& p : pairs)
    if (p.rigid) rigid.push_back(&p);
  std::stable_sort(rigid.begin(), rigid.end(), [](const PairRigidity* x, const PairRigidity* y) {
    return x->distance_mad_m / x->tolerance_m < y->distance_mad_m / y->tolerance_m;
  });
  for (const PairRigidity* p : rigid) {
    const int ra = Find(parent, index.at(p->a)), rb = Find(parent, index.at(p->b));
    if (ra == rb) continue;
    int rigid_images = 0, loose_images = 0;
    for (const auto& q : pairs) {
      const int qa = Find(parent, index.at(q.a)), qb = Find(parent, index.at(q.b));
      if ((qa == ra && qb == rb) || (qa == rb && qb == ra))
        (q.rigid ? rigid_images : loose_images) += q.images;
    }
    if (rigid_images > loose_images) parent[ra] = rb;
  }
  return parent;
}

std::map<int, int> IndexOfMarkers(const std::vector<PairRigidity>& pairs, std::set<int> ids) {
  for (const auto& p : pairs) ids.insert(p.a), ids.insert(p.b);
  std::map<int, int> index;
  for (int id : ids) index.emplace(id, static_cast<int>(index.size()));
  return index;
}

}  // namespace

std::vector<PairRigidity> SeparatingLoosePairs(const std::vector<PairRigidity>& pairs) {
  const std::map<int, int> index = IndexOfMarkers(pairs, {});
  std::vector<int> parent = JoinRigidPairs(pairs, index);
  std::vector<PairRigidity> out;
  for (const auto& p : pairs)
    if (!p.rigid && Find(parent, index.at(p.a)) != Find(parent, index.at(p.b))) out.push_back(p);
  return out;
}

Result<std::vector<ObjectMarkers>> GroupRigidMarkers(const DetectionSession& session,
                                                     const RigidityOptions& options, double tau_e,
                                                     std::vector<std::string>* warnings) {
  auto pairs = MeasurePairRigidity(session, options, tau_e);
  if (!pairs.ok()) return pairs.error();
  return GroupRigidMarkers(session, *pairs, warnings);
}

Result<std::vector<ObjectMarkers>> GroupRigidMarkers(const DetectionSession& session,
                                                     const std::vector<PairRigidity>& pairs,
                                                     std::vector<std::string>* warnings) {
  std::set<int> ids;
  for (const FrameSet& fs : session.frames)
    for (const auto& cam : fs.cameras)
      for (const auto& obs : cam) ids.insert(obs.id);
  const std::map<int, int> index = IndexOfMarkers(pairs, ids);
  std::vector<int> id_list;
  for (const auto& [id, i] : index) id_list.push_back(id);
  std::vector<int> parent = JoinRigidPairs(pairs, index);
  std::map<int, std::vector<int>> groups;  // root -> ids (ascending)
  for (size_t i = 0; i < id_list.size(); ++i)
    groups[Find(parent, static_cast<int>(i))].push_back(id_list[i]);
  std::vector<ObjectMarkers> out;
  for (auto& [root, members] : groups) {
    if (members.size() < 2) {
      if (warnings)
        warnings->push_back("marker " + std::to_string(members[0]) +
                            " moves rigidly with no other marker (left out)");
      continue;
    }
    out.push_back({"", members});
  }
  std::sort(out.begin(), out.end(), [](const ObjectMarkers& a, const ObjectMarkers& b) {
    return a.markers.front() < b.markers.front();
  });
  for (size_t i = 0; i < out.size(); ++i) out[i].id = "object" + std::to_string(i + 1);
  // A non-rigid pair inside one group: two objects joined by a pair wrongly judged rigid.
  std::map<int, size_t> group_of;
  for (size_t g = 0; g < out.size(); ++g)
    for (int id : out[g].markers) group_of[id] = g;
  for (const auto& p : pairs)
    if (!p.rigid && group_of.count(p.a) && group_of.count(p.b) && group_of[p.a] == group_of[p.b] &&
        warnings)
      warnings->push_back("markers " + std::to_string(p.a) + " and " + std::to_string(p.b) +
                          " of " + out[group_of[p.a]].id +
                          " do not move rigidly together, but are joined through other markers");
  if (out.empty())
    return MakeError("no two markers move rigidly together in the session (give --objects)");
  return out;
}

}  // namespace mct

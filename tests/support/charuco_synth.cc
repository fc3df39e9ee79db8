#include "tests/support/charuco_synth.h"

#include <cmath>
#include <filesystem>
#include <random>
#include <stdexcept>

#include <Eigen/Geometry>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/markers/dictionary.h"

namespace mct::test {

Camera CharucoTestCamera(CameraModel model) {
  Camera c;
  c.id = "cam0";
  c.width = 640;
  c.height = 480;
  c.model = model;
  if (model == CameraModel::kPinholeRadTan)
    c.params = {620.0, 618.0, 322.5, 241.3, -0.12, 0.05, 0.0005, -0.0003, 0.0};
  else
    c.params = {420.0, 419.0, 321.0, 239.5, 0.02, -0.01, 0.003, -0.001, 0.0};
  return c;
}

namespace {

constexpr double kPaperMargin = 0.02;  // m of white paper round the board

struct Canvas {
  cv::Mat image;                      // the board on its paper, 8-bit gray
  double ppm = 0.0;                   // canvas pixels per m
  double half_w = 0.0, half_h = 0.0;  // m, board half sizes (board centred on the plane origin)
};

Canvas DrawCanvas(const CharucoSynthOptions& o) {
  Canvas c;
  c.ppm = 5000.0;
  const double w = o.columns * o.square, h = o.rows * o.square;
  c.half_w = w / 2;
  c.half_h = h / 2;
  const int bw = static_cast<int>(std::lround(w * c.ppm)),
            bh = static_cast<int>(std::lround(h * c.ppm));
  const int m = static_cast<int>(std::lround(kPaperMargin * c.ppm));
  auto board =
      cv::aruco::CharucoBoard::create(o.columns, o.rows, static_cast<float>(o.square),
                                      static_cast<float>(o.marker), GetDictionary(o.dictionary_id));
  cv::Mat drawn;
  board->draw(cv::Size(bw, bh), drawn, 0, 1);
  c.image = cv::Mat(bh + 2 * m, bw + 2 * m, CV_8UC1, cv::Scalar(255));
  drawn.copyTo(c.image(cv::Rect(m, m, bw, bh)));
  // Pre-filter against aliasing: a canvas pixel is far smaller than a supersampled one.
  cv::GaussianBlur(c.image, c.image, cv::Size(0, 0), 2.0);
  return c;
}

// Board pose i: its centre aimed at a spread of image places (corners, edges, centre), tilted.
Eigen::Isometry3d ViewPose(const CharucoSynthOptions& o, int i, std::mt19937& rng) {
  static const double kPlaces[9][2] = {{0.22, 0.25}, {0.78, 0.25}, {0.22, 0.75},
                                       {0.78, 0.75}, {0.5, 0.5},   {0.5, 0.22},
                                       {0.5, 0.78},  {0.2, 0.5},   {0.8, 0.5}};
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const Camera& cam = o.camera;
  const double px = (kPlaces[i % 9][0] + 0.06 * (u01(rng) - 0.5)) * cam.width;
  const double py = (kPlaces[i % 9][1] + 0.06 * (u01(rng) - 0.5)) * cam.height;
  const double z = o.min_distance + (o.max_distance - o.min_distance) * u01(rng);
  Eigen::Vector2d xy;
  if (!Unproject(cam, Eigen::Vector2d(px, py), &xy)) xy = {0.0, 0.0};
  const double tilt = o.max_tilt_deg * M_PI / 180.0;
  const double ax = ((i % 2) ? 1 : -1) * tilt * (0.35 + 0.65 * u01(rng));
  const double ay = ((i / 2 % 2) ? 1 : -1) * tilt * (0.35 + 0.65 * u01(rng));
  const double az = 0.4 * (u01(rng) - 0.5);
  Eigen::Isometry3d camera_from_board = Eigen::Isometry3d::Identity();
  camera_from_board.linear() = (Eigen::AngleAxisd(ax, Eigen::Vector3d::UnitX()) *
                                Eigen::AngleAxisd(ay, Eigen::Vector3d::UnitY()) *
                                Eigen::AngleAxisd(az, Eigen::Vector3d::UnitZ()))
                                   .toRotationMatrix();
  camera_from_board.translation() = Eigen::Vector3d(xy.x(), xy.y(), 1.0) * z;
  return camera_from_board;
}

}  // namespace

std::vector<cv::Mat> RenderCharucoViews(const CharucoSynthOptions& o) {
  const Canvas canvas = DrawCanvas(o);
  const int ss = o.supersample, W = o.camera.width * ss, H = o.camera.height * ss;
  // Viewing rays of the supersampled pixel centres, once.
  std::vector<Eigen::Vector3d> rays(static_cast<size_t>(W) * H, Eigen::Vector3d::Zero());
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      const Eigen::Vector2d uv((u + 0.5) / ss - 0.5, (v + 0.5) / ss - 0.5);
      Eigen::Vector3d ray;
      if (UnprojectRay(o.camera, uv, &ray)) rays[static_cast<size_t>(v) * W + u] = ray;
    }
  std::mt19937 rng(o.seed);
  std::normal_distribution<double> noise(0.0, o.noise_sigma);
  const double off_x = canvas.half_w + kPaperMargin, off_y = canvas.half_h + kPaperMargin;
  std::vector<cv::Mat> views;
  for (int i = 0; i < o.views; ++i) {
    const Eigen::Isometry3d camera_from_board = ViewPose(o, i, rng);
    const Eigen::Matrix3d Rt = camera_from_board.linear().transpose();
    const Eigen::Vector3d t_b = Rt * camera_from_board.translation();  // camera centre is -t_b
    cv::Mat map_x(H, W, CV_32FC1, cv::Scalar(-1e6)), map_y(H, W, CV_32FC1, cv::Scalar(-1e6));
    for (int v = 0; v < H; ++v)
      for (int u = 0; u < W; ++u) {
        const Eigen::Vector3d d = Rt * rays[static_cast<size_t>(v) * W + u];
        if (!(d.z() > 1e-9)) continue;
        const double s = t_b.z() / d.z();  // ray hits the board plane z = 0
        const Eigen::Vector3d p = s * d - t_b;
        map_x.at<float>(v, u) = static_cast<float>((p.x() + off_x) * canvas.ppm - 0.5);
        map_y.at<float>(v, u) = static_cast<float>((p.y() + off_y) * canvas.ppm - 0.5);
      }
    cv::Mat big, small;
    cv::remap(canvas.image, big, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT,
              cv::Scalar(70));
    cv::GaussianBlur(big, big, cv::Size(0, 0), o.blur_sigma_px * ss);
    cv::resize(big, small, cv::Size(o.camera.width, o.camera.height), 0, 0, cv::INTER_AREA);
    cv::Mat f;
    small.convertTo(f, CV_64F);
    for (auto it = f.begin<double>(); it != f.end<double>(); ++it) *it += noise(rng);
    f.convertTo(small, CV_8U);  // saturates
    views.push_back(small);
  }
  return views;
}

void WriteCharucoSession(const std::string& dir, int folder, const std::vector<cv::Mat>& views) {
  const std::filesystem::path d = std::filesystem::path(dir) / std::to_string(folder);
  std::filesystem::create_directories(d);
  for (size_t n = 0; n < views.size(); ++n)
    if (!cv::imwrite((d / (std::to_string(n) + ".png")).string(), views[n]))
      throw std::runtime_error("cannot write " + d.string());
}

}  // namespace mct::test

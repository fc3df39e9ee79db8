// Imaging chain of the simulator (see imaging.h). Everything before the tone curve is linear in
// irradiance, as in a camera: blur and vignetting act on light, the CFA and noise on the sensor.
#include "capture/sim/imaging.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

namespace mct::sim {
namespace {

// Raw RGGB channel responses to a neutral grey (a daylight white balance undoes them): unequal
// gains make the demosaic's interpolation visible at every edge, as on a colour sensor.
constexpr double kGainR = 0.55, kGainG = 1.0, kGainB = 0.7;
constexpr double kRawScale = 64.0;  // float grey -> 16-bit raw for OpenCV's demosaic

double SiteGain(int row, int col) {
  if ((row & 1) == 0) return (col & 1) == 0 ? kGainR : kGainG;
  return (col & 1) == 0 ? kGainG : kGainB;
}

void Vignette(double strength, cv::Mat* img) {
  const double cx = 0.5 * (img->cols - 1), cy = 0.5 * (img->rows - 1);
  const double r2_corner = cx * cx + cy * cy;
  for (int r = 0; r < img->rows; ++r) {
    float* row = img->ptr<float>(r);
    for (int c = 0; c < img->cols; ++c) {
      const double r2 = (c - cx) * (c - cx) + (r - cy) * (r - cy);
      row[c] = static_cast<float>(row[c] * (1.0 - strength * r2 / r2_corner));
    }
  }
}

// Mosaic, sensor noise on the raw sites, bilinear demosaic, white balance, luma.
cv::Mat BayerRoundTrip(const cv::Mat& radiance, double noise_sigma, cv::RNG* rng) {
  cv::Mat raw(radiance.size(), CV_32F);
  for (int r = 0; r < raw.rows; ++r)
    for (int c = 0; c < raw.cols; ++c)
      raw.at<float>(r, c) = static_cast<float>(radiance.at<float>(r, c) * SiteGain(r, c));
  if (noise_sigma > 0.0) {
    cv::Mat n(raw.size(), CV_32F);
    rng->fill(n, cv::RNG::NORMAL, 0.0, noise_sigma);
    raw += n;
  }
  cv::Mat raw16, bgr16;
  raw.convertTo(raw16, CV_16U, kRawScale);  // saturates at 0 and 65535
  // OpenCV names Bayer patterns by the second row's first two sites: RGGB is "BG".
  cv::cvtColor(raw16, bgr16, cv::COLOR_BayerBG2BGR);
  cv::Mat bgr;
  bgr16.convertTo(bgr, CV_32FC3, 1.0 / kRawScale);
  std::vector<cv::Mat> ch;
  cv::split(bgr, ch);
  return (0.114 / kGainB) * ch[0] + (0.587 / kGainG) * ch[1] + (0.299 / kGainR) * ch[2];
}

// Baseline JPEG's loss on a grey image without a codec library (the packaged mctrack links none,
// docs/formats.md): level shift, 8x8 DCT, quantisation with the standard luminance table scaled
// by quality as libjpeg does, dequantisation, inverse DCT, rounding. Entropy coding is lossless,
// so this is the image a decoder returns, up to the codecs' integer-DCT rounding.
void JpegRoundTrip(int quality, cv::Mat* img) {
  static constexpr int kLuma[64] = {16,  11,  10,  16,  24, 40, 51,  61,  12,  12,  14,  19,  26,
                                    58,  60,  55,  14,  13, 16, 24,  40,  57,  69,  56,  14,  17,
                                    22,  29,  51,  87,  80, 62, 18,  22,  37,  56,  68,  109, 103,
                                    77,  24,  35,  55,  64, 81, 104, 113, 92,  49,  64,  78,  87,
                                    103, 121, 120, 101, 72, 92, 95,  98,  112, 100, 103, 99};
  const int scale = quality < 50 ? 5000 / quality : 200 - 2 * quality;
  float q[64];
  for (int i = 0; i < 64; ++i)
    q[i] = static_cast<float>(std::clamp((kLuma[i] * scale + 50) / 100, 1, 255));
  // Edge blocks are padded by replication, as encoders do.
  const int w = (img->cols + 7) / 8 * 8, h = (img->rows + 7) / 8 * 8;
  cv::Mat padded;
  cv::copyMakeBorder(*img, padded, 0, h - img->rows, 0, w - img->cols, cv::BORDER_REPLICATE);
  cv::Mat f;
  padded.convertTo(f, CV_32F, 1.0, -128.0);
  cv::Mat block(8, 8, CV_32F), coeff(8, 8, CV_32F);
  for (int by = 0; by < h; by += 8)
    for (int bx = 0; bx < w; bx += 8) {
      cv::Mat roi = f(cv::Rect(bx, by, 8, 8));
      cv::dct(roi, coeff);
      for (int i = 0; i < 64; ++i) {
        float& c = coeff.at<float>(i / 8, i % 8);
        c = std::round(c / q[i]) * q[i];
      }
      cv::idct(coeff, block);
      block.copyTo(roi);
    }
  f(cv::Rect(0, 0, img->cols, img->rows)).convertTo(*img, CV_8U, 1.0, 128.0);
}

}  // namespace

bool DefaultImagingChain(const RenderOptions& o) {
  return o.defocus_radius_px == 0.0 && o.motion_blur_px == 0.0 && o.gamma == 1.0 &&
         o.shoulder == 0.0 && o.vignetting == 0.0 && !o.bayer && o.jpeg_quality == 0 &&
         o.sharpen == 0.0;
}

cv::Mat DiscKernel(double radius_px) {
  if (!(radius_px > 0.0)) return cv::Mat::ones(1, 1, CV_32F);
  const int h = static_cast<int>(std::ceil(radius_px));
  cv::Mat k(2 * h + 1, 2 * h + 1, CV_32F);
  constexpr int kSub = 8;  // sub-samples per pixel per axis: the disc's edge area-sampled
  for (int y = -h; y <= h; ++y)
    for (int x = -h; x <= h; ++x) {
      int in = 0;
      for (int sy = 0; sy < kSub; ++sy)
        for (int sx = 0; sx < kSub; ++sx) {
          const double px = x - 0.5 + (sx + 0.5) / kSub, py = y - 0.5 + (sy + 0.5) / kSub;
          in += px * px + py * py <= radius_px * radius_px;
        }
      k.at<float>(y + h, x + h) = static_cast<float>(in);
    }
  return k / cv::sum(k)[0];
}

cv::Mat MotionKernel(double length_px, double angle_deg) {
  if (!(length_px > 0.0)) return cv::Mat::ones(1, 1, CV_32F);
  const int h = static_cast<int>(std::ceil(0.5 * length_px)) + 1;
  cv::Mat k = cv::Mat::zeros(2 * h + 1, 2 * h + 1, CV_32F);
  const double a = angle_deg * M_PI / 180.0, dx = std::cos(a), dy = std::sin(a);
  const int n = std::max(2, static_cast<int>(64 * length_px));
  for (int i = 0; i < n; ++i) {  // uniform exposure along the path, splatted bilinearly
    const double s = length_px * ((i + 0.5) / n - 0.5);
    const double x = h + s * dx, y = h + s * dy;
    const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
    const double fx = x - x0, fy = y - y0;
    k.at<float>(y0, x0) += static_cast<float>((1 - fx) * (1 - fy));
    k.at<float>(y0, x0 + 1) += static_cast<float>(fx * (1 - fy));
    k.at<float>(y0 + 1, x0) += static_cast<float>((1 - fx) * fy);
    k.at<float>(y0 + 1, x0 + 1) += static_cast<float>(fx * fy);
  }
  return k / cv::sum(k)[0];
}

double ToneCurve(double x, double gamma, double shoulder) {
  const double t = std::clamp(x / 255.0, 0.0, 1.0);
  double y = std::pow(t, 1.0 / gamma);
  const double knee = 1.0 - shoulder;
  // Slope 1 at the knee (continuous derivative), saturating towards 1 above it.
  if (shoulder > 0.0 && y > knee) y = knee + shoulder * std::tanh((y - knee) / shoulder);
  return 255.0 * y;
}

cv::Mat ApplyImagingChain(const cv::Mat& radiance, const RenderOptions& opt, uint64_t seed) {
  CV_Assert(radiance.type() == CV_32F);
  cv::Mat img = radiance.clone();
  if (opt.vignetting > 0.0) Vignette(opt.vignetting, &img);
  if (opt.blur_sigma_px > 0.0)
    cv::GaussianBlur(img, img, cv::Size(0, 0), opt.blur_sigma_px, opt.blur_sigma_px,
                     cv::BORDER_REFLECT);
  if (opt.defocus_radius_px > 0.0)
    cv::filter2D(img, img, -1, DiscKernel(opt.defocus_radius_px), cv::Point(-1, -1), 0.0,
                 cv::BORDER_REFLECT);
  if (opt.motion_blur_px > 0.0)
    cv::filter2D(img, img, -1, MotionKernel(opt.motion_blur_px, opt.motion_blur_deg),
                 cv::Point(-1, -1), 0.0, cv::BORDER_REFLECT);
  cv::RNG rng(seed);
  if (opt.bayer) {
    img = BayerRoundTrip(img, opt.noise_sigma, &rng);
  } else if (opt.noise_sigma > 0.0) {
    cv::Mat n(img.size(), CV_32F);
    rng.fill(n, cv::RNG::NORMAL, 0.0, opt.noise_sigma);
    img += n;
  }
  if (opt.gamma != 1.0 || opt.shoulder > 0.0) {
    for (int r = 0; r < img.rows; ++r) {
      float* row = img.ptr<float>(r);
      for (int c = 0; c < img.cols; ++c)
        row[c] = static_cast<float>(ToneCurve(row[c], opt.gamma, opt.shoulder));
    }
  }
  if (opt.sharpen > 0.0) {  // the ISP's unsharp mask, on the recorded (tone-mapped) values
    cv::Mat smooth;
    cv::GaussianBlur(img, smooth, cv::Size(0, 0), 1.0, 1.0, cv::BORDER_REFLECT);
    img += opt.sharpen * (img - smooth);
  }
  cv::Mat out;
  img.convertTo(out, CV_8U);  // rounds and saturates
  if (opt.jpeg_quality > 0) JpegRoundTrip(opt.jpeg_quality, &out);
  return out;
}

}  // namespace mct::sim

// The simulator's imaging chain after the geometric render: optics (vignetting, Gaussian,
// defocus-disc and linear motion PSFs), the sensor (additive noise, Bayer mosaic + demosaic) and
// the ISP (tone curve, JPEG). Input: scene radiance in grey levels (CV_32F, linear); output CV_8U.
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "capture/sim/scene.h"

namespace mct::sim {

// True when only the default chain is asked for (Gaussian blur + noise in 8 bits): the renderer
// keeps its fast path, which gives the same images as before these options existed.
bool DefaultImagingChain(const RenderOptions& opt);

// The full chain, in physical order: vignetting, PSFs (Gaussian, disc, motion) in linear float,
// the sensor's Gaussian noise (seeded), the Bayer mosaic with raw channel gains and OpenCV's
// bilinear demosaic back to grey, the tone curve (gamma, soft shoulder), the unsharp mask,
// 8-bit rounding, JPEG.
cv::Mat ApplyImagingChain(const cv::Mat& radiance, const RenderOptions& opt, uint64_t seed);

// The defocus disc (pillbox, area-sampled edge) and the linear motion kernel, normalised to sum 1.
cv::Mat DiscKernel(double radius_px);
cv::Mat MotionKernel(double length_px, double angle_deg);

// Tone curve on [0, 255]: y = 255 (x / 255)^(1 / gamma), then a soft shoulder that compresses
// the top `shoulder` fraction of the range (0: none) smoothly into saturation.
double ToneCurve(double x, double gamma, double shoulder);

}  // namespace mct::sim

// mctrackd.yaml's camera backend keys (daemon/daemon_config.h): Aravis, V4L2, libcamera and
// free-running sim cameras, and the per-backend example configs in config/examples/.
#include <gtest/gtest.h>

#include "tests/support/daemon_config_fixture.h"

namespace mct {
namespace {

TEST_F(DaemonConfigTest, AravisKeys) {
  const std::string v4l2 = "backend: v4l2\n    params: {device: /dev/video0}";
  auto r = Read(Edit(v4l2,
                     "backend: aravis\n    params: {device: 10.0.0.2, trigger: freerun, fps: 60, "
                     "pixel_format: Mono12, offset_x: 8, binning: 2, packet_size: 8192, "
                     "packet_delay_ns: 2000, packet_resend: false, trigger_source: Line1, "
                     "trigger_activation: FallingEdge}"));
  ASSERT_TRUE(r.ok()) << r.error().message;
  const auto& a = std::get<AravisBackendOptions>(r->cameras[0].backend);
  EXPECT_EQ(a.trigger, TriggerMode::kFreerun);
  EXPECT_EQ(a.fps, 60.0);
  EXPECT_EQ(a.pixel_format, "Mono12");
  EXPECT_EQ(a.offset_x, 8);
  EXPECT_EQ(a.binning, 2);
  EXPECT_EQ(a.packet_size, 8192);
  EXPECT_EQ(a.packet_delay_ns, 2000);
  EXPECT_FALSE(a.packet_resend);
  EXPECT_EQ(a.trigger_source, "Line1");
  EXPECT_EQ(a.trigger_activation, "FallingEdge");
  ExpectError(Edit(v4l2, "backend: aravis\n    params: {serial: s, pixel_format: YUV422}"),
              "cameras[0].params.pixel_format", "'YUV422'");
  ExpectError(Edit(v4l2, "backend: aravis\n    params: {serial: s, trigger_activation: Up}"),
              "cameras[0].params.trigger_activation", "'Up'");
  ExpectError(Edit(v4l2, "backend: aravis\n    params: {serial: s, packet_size: 100}"),
              "cameras[0].params.packet_size", "576");
  ExpectError(Edit(v4l2, "backend: aravis\n    params: {serial: s, fps: 0}"),
              "cameras[0].params.fps", "Hz");
  ExpectError(Edit(v4l2, "backend: aravis\n    params: {serial: s, binning: 0}"),
              "cameras[0].params.binning", "1");
  // One trigger mode and one rate per config (frame sets group by trigger or by nearest stamps).
  const std::string two = Edit(v4l2, "backend: aravis\n    params: {serial: s}");
  ExpectError(two + "  - {id: cam1, backend: aravis, params: {serial: t, trigger: hardware}}\n",
              "cameras[1].params", "one trigger mode at one rate");
  ExpectError(two + "  - {id: cam1, backend: aravis, params: {serial: t, fps: 60}}\n",
              "cameras[1].params", "trigger and fps must equal cameras[0]'s");
}

TEST_F(DaemonConfigTest, V4l2AndLibcameraKeys) {
  auto r = Read(Edit("{device: /dev/video0}",
                     "{device: /dev/video3, format: MJPEG, fps: 60, buffers: 6, exposure_us: 800, "
                     "gain: 12}"));
  ASSERT_TRUE(r.ok()) << r.error().message;
  const auto& v = std::get<V4l2BackendOptions>(r->cameras[0].backend);
  EXPECT_EQ(v.device, "/dev/video3");
  EXPECT_EQ(v.format, "MJPEG");
  EXPECT_EQ(v.width, 640);  // cam0's calibrated size
  EXPECT_EQ(v.height, 480);
  EXPECT_EQ(v.fps, 60.0);
  EXPECT_EQ(v.buffers, 6);
  EXPECT_EQ(v.exposure_us, std::optional<double>(800.0));
  EXPECT_EQ(v.gain, std::optional<int64_t>(12));
  const std::string lc =
      "backend: libcamera\n    params: {camera: \"/base/imx\", role: viewfinder, "
      "format: YUYV, width: 640, height: 480, fps: 30, buffers: 3, gain: 2.5}";
  auto l = Read(Edit("backend: v4l2\n    params: {device: /dev/video0}", lc));
  ASSERT_TRUE(l.ok()) << l.error().message;
  const auto& lo = std::get<LibcameraBackendOptions>(l->cameras[0].backend);
  EXPECT_EQ(lo.camera, "/base/imx");
  EXPECT_EQ(lo.role, "viewfinder");
  EXPECT_EQ(lo.format, "YUYV");
  EXPECT_EQ(lo.buffers, 3);
  EXPECT_EQ(lo.gain, std::optional<double>(2.5));

  ExpectError(Edit("{device: /dev/video0}", "{device: /dev/video0, width: 320, height: 240}"),
              "cameras[0].params.width",
              "320x240 is not the calibrated size of camera 'cam0' (640x480)");
  ExpectError(Edit("{device: /dev/video0}", "{device: /dev/video0, width: 640}"),
              "cameras[0].params", "give both width and height, or neither");
  ExpectError(Edit("{device: /dev/video0}", "{device: /dev/video0, format: MJPG}"),
              "cameras[0].params.format",
              "unknown V4L2 pixel format 'MJPG' (GREY, Y16, YUYV, MJPEG)");
  ExpectError(Edit("{device: /dev/video0}", "{device: /dev/video0, buffers: 3}"),
              "cameras[0].params.buffers", "4..32");
  ExpectError(Edit("{device: /dev/video0}", "{device: /dev/video0, fps: 0}"),
              "cameras[0].params.fps", "(0, 10000]");
  ExpectError(Append("  - {id: cam1, backend: v4l2, params: {device: /dev/video1, fps: 25}}\n"),
              "cameras[1].params.fps", "fps must equal cameras[0]'s");
  ExpectError(Edit("backend: v4l2\n    params: {device: /dev/video0}",
                   "backend: libcamera\n    params: {camera: x, gain: 0.5}"),
              "cameras[0].params.gain", ">= 1");
  ExpectError(Edit("backend: v4l2\n    params: {device: /dev/video0}",
                   "backend: libcamera\n    params: {camera: x, role: still}"),
              "cameras[0].params.role", "unknown stream role 'still' (raw, viewfinder)");
}

// Free-running sim cameras (docs/cameras.md, "Synchronisation"): per-camera offset and rate,
// only with trigger: freerun; the compensation switch and the sync channel.
TEST_F(DaemonConfigTest, FreeRunningSimKeys) {
  const std::string cams =
      "calibration: calibration.yaml\n"
      "tracker: {skew_compensation: false}\n"
      "lcm: {sync_channel: SYNC}\n"
      "cameras:\n"
      "  - {id: cam0, backend: sim, params: {preset: rig3, trigger: freerun}}\n"
      "  - {id: cam1, backend: sim, params: {preset: rig3, trigger: freerun, "
      "time_offset_ms: 7.5, rate_ppm: -40}}\n";
  auto r = Read(cams);
  ASSERT_TRUE(r.ok()) << r.error().message;
  const auto& s1 = std::get<SimBackendOptions>(r->cameras[1].backend);
  EXPECT_EQ(s1.trigger, capture::SimTrigger::kFreerun);
  EXPECT_EQ(s1.time_offset_ns, 7'500'000);
  EXPECT_EQ(s1.rate_ppm, -40.0);
  EXPECT_FALSE(r->tracker.skew_compensation);
  EXPECT_TRUE(DaemonOptions().tracker.skew_compensation);
  EXPECT_EQ(r->lcm.sync_channel, "SYNC");
  EXPECT_EQ(DaemonOptions().lcm.sync_channel, "MCTRACK_SYNC");
  ExpectError(
      "calibration: calibration.yaml\ncameras:\n"
      "  - {id: cam0, backend: sim, params: {preset: rig3, time_offset_ms: 5}}\n",
      "cameras[0].params.trigger", "time_offset_ms and rate_ppm need trigger: freerun");
  ExpectError(
      "calibration: calibration.yaml\ncameras:\n"
      "  - {id: cam0, backend: sim, params: {preset: rig3, trigger: freerun}}\n"
      "  - {id: cam1, backend: sim, params: {preset: rig3}}\n",
      "cameras[1].params", "trigger and realtime_grid must equal cameras[0]'s");
}

TEST_F(DaemonConfigTest, BackendExamplesParse) {
  // aravis.yaml names four cameras: cli.daemon_cameras checks it against a 5-camera rig.
  for (const char* name : {"sim", "replay", "v4l2", "libcamera"}) {
    if (std::string(name) == "replay") dir_.Write("recording/README", "a session folder\n");
    auto r = Read(ReadText(kSource + "/config/examples/" + name + ".yaml"));
    ASSERT_TRUE(r.ok()) << name << ": " << r.error().message;
    EXPECT_EQ(std::string(BackendName(r->cameras[0].backend)), name);
  }
}

// One options tree: the core structs' defaults are the config's, the keys land in core fields.
}  // namespace
}  // namespace mct

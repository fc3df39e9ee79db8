// mctrackd.yaml (daemon/daemon_config.h): the shipped example parses to the documented values,
// defaults apply, and every kind of bad config fails with one line naming the file and the key.
// The camera backends' keys: test_daemon_config_backends.cc.
#include <gtest/gtest.h>

#include <set>
#include <string>

#include "tests/support/daemon_config_fixture.h"

namespace mct {
namespace {

TEST_F(DaemonConfigTest, ExampleParses) {
  auto r = Read(ReadText(kSource + "/daemon/config/example.yaml"));
  ASSERT_TRUE(r.ok()) << r.error().message;
  const DaemonOptions& o = *r;
  EXPECT_EQ(o.calibration_path, dir_.File("calibration.yaml"));
  ASSERT_EQ(o.calibration.cameras.size(), 2u);
  EXPECT_EQ(o.lcm.url, "udpm://239.255.76.67:7667?ttl=0");
  ASSERT_EQ(o.cameras.size(), 2u);
  EXPECT_EQ(o.cameras[0].id, "cam0");
  const auto* ar = std::get_if<AravisBackendOptions>(&o.cameras[0].backend);
  ASSERT_NE(ar, nullptr);
  EXPECT_EQ(ar->serial, "21234567");
  EXPECT_TRUE(ar->device.empty());
  EXPECT_EQ(ar->trigger, TriggerMode::kHardware);
  ASSERT_TRUE(ar->exposure_us.has_value());
  EXPECT_EQ(*ar->exposure_us, 2000.0);
  EXPECT_EQ(o.cameras[0].cpu, std::optional<int>(2));
  EXPECT_EQ(o.cameras[0].rt_priority, std::optional<int>(10));
  const auto* v = std::get_if<V4l2BackendOptions>(&o.cameras[1].backend);
  ASSERT_NE(v, nullptr);
  EXPECT_EQ(v->device, "/dev/video0");
  EXPECT_EQ(std::string(BackendName(o.cameras[1].backend)), "v4l2");
  EXPECT_FALSE(o.cameras[1].cpu.has_value());
  EXPECT_EQ(o.objects, std::vector<std::string>{"box"});
  EXPECT_EQ(o.detector.markers.refinement, CornerRefinement::kEdgeLines);
  EXPECT_EQ(o.log_level, LogLevel::kInfo);
  std::string why;
  EXPECT_TRUE(o.Check(&why)) << why;
}

TEST_F(DaemonConfigTest, DefaultsAndExplicitValues) {
  auto r = Read(kMinimal);
  ASSERT_TRUE(r.ok()) << r.error().message;
  const DaemonOptions d;  // what an absent key means
  EXPECT_EQ(r->lcm.url, d.lcm.url);
  EXPECT_EQ(r->lcm.pose_channel_prefix, "MCTRACK_POSE_");
  EXPECT_EQ(r->lcm.detections_channel_prefix, "MCTRACK_DETECTIONS_");
  EXPECT_EQ(r->lcm.status_channel, "MCTRACK_STATUS");
  EXPECT_FALSE(r->lcm.publish_detections);
  EXPECT_EQ(r->cameras[0].pool_frames, 8);
  EXPECT_EQ(std::get<V4l2BackendOptions>(r->cameras[0].backend).format, "GREY");
  EXPECT_EQ(r->objects, std::vector<std::string>{"box"});  // default: all calibrated objects
  EXPECT_TRUE(r->objects_from_calibration);                // ... also of a reloaded calibration
  EXPECT_EQ(r->frame_sets.tolerance_fraction, 0.25);
  EXPECT_EQ(r->tracker.lost_after_frames, 5);
  EXPECT_FALSE(r->tracker_rt_priority.has_value());  // SCHED_OTHER unless given
  EXPECT_EQ(r->watchdog_stall_ms, 250.0);
  EXPECT_FALSE(r->detector.markers.rescue_rejected || r->detector.markers.rescue_clear);

  const std::string scene = dir_.Write("sub/scene.yaml", "x: 1\n");
  std::filesystem::create_directories(dir_.File("rec"));
  auto e = Read(std::string(
      "calibration: ./calibration.yaml\n"
      "lcm: {url: 'memq://', publish_detections: yes, status_channel: S}\n"
      "cameras:\n"
      "  - {id: cam1, backend: sim, params: {scene: sub/scene.yaml, fps: 60}, pool_frames: 3}\n"
      "  - {id: cam0, backend: sim, params: {scene: sub/../sub/scene.yaml, fps: 60}}\n"
      "detector: {dictionary: 4X4_100, refinement: contour, inverted: true, roi_search: off,\n"
      "           rescue_rejected: true, rescue_clear: true,\n"
      "           full_frame_every_n: 1, full_frame_search: inline, refine_tracked: no}\n"
      "tracker: {loss: cauchy, loss_px: 1.5, outlier_px: 4, lost_after_frames: 2,\n"
      "          rt_priority: 12}\n"
      "frame_sets: {tolerance_fraction: 0.1, deadline_ms: 20}\n"
      "threads: 3\nlog_level: debug\nwatchdog: {stall_ms: 500}\n"));
  ASSERT_TRUE(e.ok()) << e.error().message;
  EXPECT_EQ(e->lcm.url, "memq://");
  EXPECT_TRUE(e->lcm.publish_detections);
  EXPECT_EQ(e->lcm.status_channel, "S");
  const auto& sim = std::get<SimBackendOptions>(e->cameras[0].backend);
  EXPECT_EQ(sim.scene_file, scene);  // resolved against the config's folder
  EXPECT_EQ(sim.fps, 60.0);
  EXPECT_EQ(e->cameras[0].pool_frames, 3);
  EXPECT_EQ(e->detector.markers.dictionary, "4X4_100");
  EXPECT_EQ(e->detector.markers.refinement, CornerRefinement::kContour);
  EXPECT_TRUE(e->detector.markers.inverted);
  EXPECT_TRUE(e->detector.markers.rescue_rejected);
  EXPECT_TRUE(e->detector.markers.rescue_clear);
  EXPECT_FALSE(e->detector.roi_search);
  EXPECT_FALSE(e->detector.tracking.refine_tracked);
  EXPECT_EQ(e->tracker.loss, RobustLoss::kCauchy);
  EXPECT_EQ(e->tracker.loss_px, 1.5);
  EXPECT_EQ(e->tracker.outlier_px, 4.0);
  EXPECT_EQ(e->tracker_rt_priority, std::optional<int>(12));
  EXPECT_EQ(e->frame_sets.deadline_ns, 20000000);
  EXPECT_EQ(e->threads, 3);
  EXPECT_EQ(e->log_level, LogLevel::kDebug);
  EXPECT_EQ(e->watchdog_stall_ms, 500.0);
}

TEST_F(DaemonConfigTest, StructureErrorsNameTheKey) {
  ExpectError(Edit("backend: v4l2", "backend: gige"), "cameras[0].backend",
              "unknown backend 'gige' (sim, replay, aravis, v4l2, libcamera)");
  ExpectError(Append("colour: red\n"), "colour", "unknown key");
  ExpectError(Append("lcm: {urls: 'memq://'}\n"), "lcm.urls", "unknown key");
  ExpectError(Append("    fps: 30\n"), "cameras[0].fps", "unknown key");
  ExpectError(Edit("{device: /dev/video0}", "{device: /dev/video0, serial: 5}"),
              "cameras[0].params.serial", "unknown key for backend 'v4l2'");
  ExpectError(Append("threads: many\n"), "threads", "must be an integer");
  ExpectError(Append("    pool_frames: 2.5\n"), "cameras[0].pool_frames", "must be an integer");
  ExpectError(Append("lcm: {publish_detections: maybe}\n"), "lcm.publish_detections",
              "true or false");
  ExpectError(Append("tracker: {loss_px: [1]}\n"), "tracker.loss_px", "must be a number");
  ExpectError(Append("detector: 3\n"), "detector", "must be a mapping");
  ExpectError(Append("log_level: verbose\n"), "log_level", "unknown log level 'verbose'");
  ExpectError(Append("detector: {refinement: best}\n"), "detector.refinement", "'best'");
  ExpectError("cameras: []\ncalibration: calibration.yaml\n", "cameras", "non-empty list");
  ExpectError("cameras: [{id: cam0, backend: sim, params: {preset: rig3}}]\n", "calibration",
              "missing");
  ExpectError(Edit("    backend: v4l2\n", ""), "cameras[0].backend", "missing");
}

// Scale-out keys (docs/scale-out.md): role, node.id, fuse.*; role all is the default.
TEST_F(DaemonConfigTest, RolesAndFuseKeys) {
  auto all = Read(kMinimal);
  ASSERT_TRUE(all.ok()) << all.error().message;
  EXPECT_EQ(all->role, Role::kAll);
  EXPECT_FALSE(all->node_id.empty());  // the host name
  EXPECT_TRUE(all->fuse.cameras.empty());
  EXPECT_EQ(all->lcm.node_detections_channel_prefix, "MCTRACK_NODE_DETECTIONS_");
  EXPECT_FALSE(all->node_rt_priority.has_value());  // SCHED_OTHER unless given
  auto det = Read(Append("role: detect\nnode: {id: hall-a, rt_priority: 11}\n"));
  ASSERT_TRUE(det.ok()) << det.error().message;
  EXPECT_EQ(det->role, Role::kDetect);
  EXPECT_EQ(det->node_id, "hall-a");
  EXPECT_EQ(det->node_rt_priority, std::optional<int>(11));
  // A fusion node without local cameras, receiving both of the calibration's.
  auto fuse = Read(
      "calibration: calibration.yaml\ncameras: []\nrole: fuse\n"
      "fuse: {cameras: [cam0, cam1], fps: 60, node_timeout_ms: 300, queue_items: 64}\n");
  ASSERT_TRUE(fuse.ok()) << fuse.error().message;
  EXPECT_EQ(fuse->role, Role::kFuse);
  EXPECT_EQ(fuse->fuse.cameras, (std::vector<std::string>{"cam0", "cam1"}));
  EXPECT_EQ(fuse->fuse.fps, 60.0);
  EXPECT_EQ(fuse->fuse.node_timeout_ms, 300.0);
  EXPECT_EQ(fuse->fuse.queue_items, 64);
  ExpectError(Append("role: relay\n"), "role", "'relay'");
  ExpectError(Append("node: {id: ''}\n"), "node.id", "1..64 chars");
  ExpectError(Append("role: detect\nnode: {rt_priority: 0}\n"), "node.rt_priority", "1..99");
  // Role all sends and receives no node messages: the key would do nothing there.
  ExpectError(Append("node: {rt_priority: 10}\n"), "node.rt_priority", "role all has no node");
  ExpectError(Append("fuse: {cameras: [cam1], fps: 30}\n"), "fuse.cameras", "only for role fuse");
  ExpectError(Append("role: fuse\nfuse: {cameras: [cam0], fps: 30}\n"), "fuse.cameras[0]",
              "is a local camera");
  ExpectError(Append("role: fuse\nfuse: {cameras: [cam1]}\n"), "fuse.fps", "frame rate");
  ExpectError(Append("role: fuse\nfuse: {fps: 30}\n"), "fuse.cameras", "needs cameras");
  ExpectError(Append("role: fuse\nfuse: {cameras: [cam9], fps: 30}\n"), "fuse.cameras[0]",
              "not in the calibration");
  ExpectError(Append("role: fuse\nfuse: {cameras: [cam1, cam1], fps: 30}\n"), "fuse.cameras[1]",
              "duplicate");
  ExpectError(Append("lcm: {node_detections_channel_prefix: 'A.*'}\n"),
              "lcm.node_detections_channel_prefix", "letters");
  ExpectError("calibration: calibration.yaml\ncameras: []\nrole: detect\n", "cameras",
              "non-empty list");
}

TEST_F(DaemonConfigTest, ValueErrorsNameTheKeyAndLine) {
  auto r = Read(Append("frame_sets:\n  tolerance_fraction: 0.6\n"));
  ASSERT_FALSE(r.ok());
  // kMinimal has 5 lines; tolerance_fraction is on line 7.
  EXPECT_EQ(
      r.error().message.rfind(dir_.File("mctrackd.yaml") + ":7: frame_sets.tolerance_fraction", 0),
      0u)
      << r.error().message;
  ExpectError(Append("    pool_frames: 1\n"), "cameras[0].pool_frames", "2..1024");
  ExpectError(Append("    rt_priority: 0\n"), "cameras[0].rt_priority", "1..99");
  ExpectError(Append("    cpu: -1\n"), "cameras[0].cpu", "CPU number");
  ExpectError(Edit("/dev/video0", "/dev/sda"), "cameras[0].params.device", "/dev/videoN");
  ExpectError(Edit("{device: /dev/video0}", "{device: /dev/video0, format: RGB3}"),
              "cameras[0].params.format", "'RGB3'");
  ExpectError(Edit("backend: v4l2\n    params: {device: /dev/video0}",
                   "backend: aravis\n    params: {device: a, serial: b}"),
              "cameras[0].params", "exactly one of device, serial");
  ExpectError(Edit("backend: v4l2\n    params: {device: /dev/video0}",
                   "backend: aravis\n    params: {serial: b, trigger: line1}"),
              "cameras[0].params.trigger", "unknown trigger mode 'line1'");
  ExpectError(Edit("backend: v4l2\n    params: {device: /dev/video0}",
                   "backend: sim\n    params: {preset: rig3, scene: s.yaml}"),
              "cameras[0].params", "exactly one of preset, scene");
  ExpectError(Edit("backend: v4l2\n    params: {device: /dev/video0}", "backend: libcamera"),
              "cameras[0].params.camera", "missing");
  ExpectError(Append("tracker: {loss_px: 0}\n"), "tracker.loss_px", "> 0");
  ExpectError(Append("tracker: {lost_after_frames: 0}\n"), "tracker.lost_after_frames", ">= 1");
  ExpectError(Append("tracker: {rt_priority: 100}\n"), "tracker.rt_priority", "1..99");
  ExpectError(Append("detector: {dictionary: DICT_9X9_1}\n"), "detector.dictionary",
              "unknown marker dictionary");
  ExpectError(Append("detector: {full_frame_every_n: 0}\n"), "detector.full_frame_every_n", ">= 1");
  ExpectError(Append("detector: {full_frame_search: later}\n"), "detector.full_frame_search",
              "background, inline");
  ExpectError(Append("watchdog: {stall_ms: 0}\n"), "watchdog.stall_ms", "> 0");
  ExpectError(Append("threads: -2\n"), "threads", "0..256");
  ExpectError(Append("lcm: {pose_channel_prefix: ''}\n"), "lcm.pose_channel_prefix", "empty");
  // All sim cameras come from one SimRig.
  ExpectError(
      "calibration: calibration.yaml\ncameras:\n"
      "  - {id: cam0, backend: sim, params: {preset: rig3}}\n"
      "  - {id: cam1, backend: sim, params: {preset: box}}\n",
      "cameras[1].params", "must equal cameras[0]'s");
}

// cameras[i].response_gamma: the camera's tone curve for its corner estimator. Unset: the
// calibration's cameras[].response_gamma (what `recalibrate` wrote), linear if it has none.
TEST_F(DaemonConfigTest, CameraResponseGamma) {
  auto d = Read(kMinimal);
  ASSERT_TRUE(d.ok()) << d.error().message;
  EXPECT_FALSE(d->cameras[0].response_gamma.has_value());
  EXPECT_EQ(CameraResponseGamma(*d, 0), 1.0);
  auto g = Read(Append("    response_gamma: 2.18\n"));
  ASSERT_TRUE(g.ok()) << g.error().message;
  EXPECT_EQ(g->cameras[0].response_gamma, 2.18);
  EXPECT_EQ(CameraResponseGamma(*g, 0), 2.18);
  // The calibration's, unless the config sets one.
  std::string cal = Calib();
  const std::string cam0 = "rig_from_camera: {q: [1.0, 0.0, 0.0, 0.0], t: [0.0, 0.0, 0.0]}\n";
  ASSERT_NE(cal.find(cam0), std::string::npos);
  dir_.Write("calibration.yaml",
             cal.replace(cal.find(cam0), cam0.size(), cam0 + "    response_gamma: 1.7\n"));
  auto c = Read(kMinimal);
  ASSERT_TRUE(c.ok()) << c.error().message;
  EXPECT_EQ(CameraResponseGamma(*c, 0), 1.7);
  auto both = Read(Append("    response_gamma: 2.18\n"));
  ASSERT_TRUE(both.ok()) << both.error().message;
  EXPECT_EQ(CameraResponseGamma(*both, 0), 2.18);
  ExpectError(Append("    response_gamma: 9\n"), "cameras[0].response_gamma", "5");
  ExpectError(Append("    response_gamma: 0\n"), "cameras[0].response_gamma", "0.2");
}

TEST_F(DaemonConfigTest, LcmUrl) {
  ExpectError(Append("lcm: {url: 'tcp://1.2.3.4:5'}\n"), "lcm.url",
              "unsupported scheme (udpm://, memq://, file://)");
  ExpectError(Append("lcm: {url: 'udpm://192.168.1.2:7667'}\n"), "lcm.url", "multicast");
  ExpectError(Append("lcm: {url: 'udpm://239.1.1.1:70000'}\n"), "lcm.url", "port");
  ExpectError(Append("lcm: {url: 'file://'}\n"), "lcm.url", "needs a path");
  for (const char* ok :
       {"udpm://239.1.1.1:7667?ttl=1", "udpm://", "memq://", "file:///tmp/x.lcm?mode=w"}) {
    auto r = Read(Append(std::string("lcm: {url: '") + ok + "'}\n"));
    EXPECT_TRUE(r.ok()) << ok << ": " << r.error().message;
  }
  // The scale-out URLs: checked as lcm.url, empty = lcm.url.
  ExpectError(Append("lcm: {node_detections_url: 'udpm://10.1.1.1:7668'}\n"),
              "lcm.node_detections_url", "multicast");
  ExpectError(Append("lcm: {predictions_url: 'udpm://239.1.1.1:0'}\n"), "lcm.predictions_url",
              "port");
  auto d = Read(kMinimal);
  ASSERT_TRUE(d.ok()) << d.error().message;
  EXPECT_EQ(d->lcm.NodeDetectionsUrl(), d->lcm.url);
  EXPECT_EQ(d->lcm.PredictionsUrl(), d->lcm.url);
  auto s =
      Read(Append("lcm: {url: 'udpm://239.1.1.1:7667?ttl=1', node_detections_url: "
                  "'udpm://239.1.1.1:7668?ttl=1&recv_buf_size=8388608', predictions_url: "
                  "'udpm://239.1.1.1:7669?ttl=1'}\n"));
  ASSERT_TRUE(s.ok()) << s.error().message;
  EXPECT_EQ(s->lcm.NodeDetectionsUrl(), "udpm://239.1.1.1:7668?ttl=1&recv_buf_size=8388608");
  EXPECT_EQ(s->lcm.PredictionsUrl(), "udpm://239.1.1.1:7669?ttl=1");
  // The scale-out receivers' socket buffer: added to udpm URLs that do not set one.
  EXPECT_EQ(UdpmWithRecvBuf("udpm://239.1.1.1:7668?ttl=1", 4096),
            "udpm://239.1.1.1:7668?ttl=1&recv_buf_size=4096");
  EXPECT_EQ(UdpmWithRecvBuf("udpm://239.1.1.1:7668", 4096),
            "udpm://239.1.1.1:7668?recv_buf_size=4096");
  EXPECT_EQ(UdpmWithRecvBuf("udpm://239.1.1.1:7668?recv_buf_size=9", 4096),
            "udpm://239.1.1.1:7668?recv_buf_size=9");
  EXPECT_EQ(UdpmWithRecvBuf("memq://", 4096), "memq://");
}

// lcm.predictions_per_node: each node's port derived from its id (stable: FNV-1a), the group and
// options kept; ports that would take another URL's traffic refused.
TEST_F(DaemonConfigTest, PredictionsPerNode) {
  LcmOptions o;
  o.predictions_url = "udpm://239.1.1.1:7669?ttl=1";
  EXPECT_EQ(o.NodePredictionsUrl("det-a"), o.predictions_url);  // off: the one URL
  o.predictions_per_node = true;
  ASSERT_TRUE(o.Check());
  const std::string a = o.NodePredictionsUrl("det-a");
  EXPECT_EQ(a, o.NodePredictionsUrl("det-a"));
  EXPECT_NE(a, o.NodePredictionsUrl("det-b"));
  // FNV-1a 32 of "det-a" = 0xd624f0f4 -> % 64 = 52: port 7669 + 1 + 52 (the same on every host).
  EXPECT_EQ(a, "udpm://239.1.1.1:7722?ttl=1");
  std::set<std::string> urls;
  for (int i = 0; i < 16; ++i) {
    const std::string u = o.NodePredictionsUrl("node" + std::to_string(i));
    const int port = std::stoi(u.substr(u.rfind(':') + 1));
    EXPECT_GT(port, 7669);
    EXPECT_LE(port, 7669 + kPredictionPorts);
    EXPECT_EQ(u.substr(0, 17), "udpm://239.1.1.1:");
    urls.insert(u);
  }
  EXPECT_GE(urls.size(), 12u);  // spread (a few collisions share a port: correct, less saving)
  o.node_detections_url = "udpm://239.1.1.1:7700?ttl=1";  // inside 7670..7733
  std::string why;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("predictions_per_node"), std::string::npos) << why;
  o.node_detections_url = "udpm://239.1.1.1:7668?ttl=1";
  EXPECT_TRUE(o.Check());
  o.predictions_url = "memq://";
  EXPECT_FALSE(o.Check());
}

// control.*: the socket of `mctrack record` through the service (daemon/control_socket.h).
TEST_F(DaemonConfigTest, ControlSocket) {
  auto d = Read(kMinimal);
  ASSERT_TRUE(d.ok()) << d.error().message;
  EXPECT_EQ(d->control.socket, "");
  EXPECT_EQ(d->control.group, "mctrack");
  unsetenv("RUNTIME_DIRECTORY");
  EXPECT_EQ(ServiceControlSocket(d->control), "");  // started by hand: no socket
  EXPECT_EQ(ClientControlSocket(d->control), "/run/mctrack/control.sock");
  setenv("RUNTIME_DIRECTORY", "/run/mctrack:/run/other", 1);
  EXPECT_EQ(ServiceControlSocket(d->control), "/run/mctrack/control.sock");
  unsetenv("RUNTIME_DIRECTORY");
  auto r = Read(Append("control: {socket: run/ctl.sock, group: operators}\n"));
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->control.socket, dir_.File("run/ctl.sock"));  // relative: to the config's folder
  EXPECT_EQ(r->control.group, "operators");
  EXPECT_EQ(ServiceControlSocket(r->control), dir_.File("run/ctl.sock"));
  ExpectError(Append("control: {sock: x}\n"), "control.sock", "unknown");
  ExpectError(Append("control: {group: ''}\n"), "control.group", "empty");
  ExpectError(Append("control: {socket: /" + std::string(120, 'x') + "}\n"), "control.socket",
              "longer");
}

TEST_F(DaemonConfigTest, CrossChecksAgainstTheCalibration) {
  ExpectError(Edit("calibration.yaml", "nosuch.yaml"), "calibration", "nosuch.yaml");
  ExpectError(Edit("id: cam0", "id: cam7"), "cameras[0].id",
              "camera 'cam7' is not in the calibration (cam0, cam1)");
  ExpectError(Append("  - {id: cam0, backend: v4l2, params: {device: /dev/video1}}\n"),
              "cameras[1].id", "duplicate camera id 'cam0' (also cameras[0])");
  ExpectError(Append("objects: [box, lid]\n"), "objects[1]",
              "object 'lid' is not in the calibration (box)");
  ExpectError(Append("objects: [box, box]\n"), "objects[1]", "duplicate object 'box'");
  ExpectError(Edit("backend: v4l2\n    params: {device: /dev/video0}",
                   "backend: replay\n    params: {path: nosuch}"),
              "cameras[0].params.path", "no such folder '" + dir_.File("nosuch") + "'");
  ExpectError(Edit("backend: v4l2\n    params: {device: /dev/video0}",
                   "backend: sim\n    params: {scene: none.yaml}"),
              "cameras[0].params.scene", "no such file");
  // A broken calibration: its own message, under the calibration key.
  std::string bad = Calib();
  bad.replace(bad.find("version: 1"), 10, "version: 2");
  dir_.Write("calibration.yaml", bad);
  ExpectError(kMinimal, "calibration", "unsupported version");
}

TEST_F(DaemonConfigTest, MarkerIdsAcrossObjects) {
  // A second object re-using marker 7 of "box".
  const std::string lid =
      "  - id: lid\n    reference_marker: 7\n    markers:\n"
      "      - {id: 7, size: 0.04, object_from_marker: {q: [1.0, 0.0, 0.0, 0.0], t: [0, 0, 0]}}\n";
  dir_.Write("calibration.yaml", Calib() + lid);
  ExpectError(kMinimal, "calibration", "marker 7 is on both objects 'box' and 'lid'");
  // Distinct ids are fine, but must fit the dictionary.
  std::string ok = lid;
  for (const std::string from : {"marker: 7", "id: 7,"})
    ok.replace(ok.find(from), from.size(), from == "id: 7," ? "id: 60," : "marker: 60");
  dir_.Write("calibration.yaml", Calib() + ok);
  ExpectError(kMinimal, "detector.dictionary", "marker 60 of object 'lid' is outside");
  auto r = Read(Append("detector: {dictionary: DICT_4X4_100}\n"));
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->objects, (std::vector<std::string>{"box", "lid"}));
  // A listed object: those only, also after a reload.
  r = Read(Append("detector: {dictionary: DICT_4X4_100}\nobjects: [lid]\n"));
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->objects, (std::vector<std::string>{"lid"}));
  EXPECT_FALSE(r->objects_from_calibration);
}

TEST_F(DaemonConfigTest, SyntaxErrorAndMissingFile) {
  auto r = Read("cameras: [\n");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("YAML syntax error"), std::string::npos) << r.error().message;
  auto m = ReadDaemonConfig(dir_.File("absent.yaml"));
  ASSERT_FALSE(m.ok());
  EXPECT_NE(m.error().message.find("absent.yaml"), std::string::npos);
}

}  // namespace
}  // namespace mct

namespace mct {
namespace {

// Regressions (issue 12, "silently wrong"): yaml-cpp keeps the first of two equal keys, so a
// second `cameras:` or `loss_px:` was silently dropped; 1e400 and .nan reached the options.
TEST_F(DaemonConfigTest, DuplicateKeysAreRefused) {
  ExpectError(Append("threads: 1\nthreads: 2\n"), "threads", "duplicate key (first on line 6)");
  ExpectError(Append("tracker:\n  loss_px: 1\n  loss_px: 3\n"), "tracker.loss_px", "duplicate key");
  ExpectError(Append("    pool_frames: 4\n    pool_frames: 5\n"), "cameras[0].pool_frames",
              "duplicate key");
  ExpectError(Edit("{device: /dev/video0}", "{device: /dev/video0, device: /dev/video1}"),
              "cameras[0].params.device", "duplicate key");
  ExpectError(Append("cameras: []\n"), "cameras", "duplicate key (first on line 2)");
  auto r = Read(Append("lcm:\n  url: 'memq://'\n  url: 'udpm://'\n"));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().message.rfind(dir_.File("mctrackd.yaml") + ":8: lcm.url: duplicate", 0), 0u)
      << r.error().message;
}

TEST_F(DaemonConfigTest, NonFiniteAndOverflowingNumbersAreRefused) {
  ExpectError(Append("tracker: {loss_px: 1e400}\n"), "tracker.loss_px",
              "'1e400' is out of the range of a double");
  ExpectError(Append("frame_sets: {deadline_ms: .inf}\n"), "frame_sets.deadline_ms",
              "not a finite number");
  ExpectError(Append("watchdog: {stall_ms: .nan}\n"), "watchdog.stall_ms", "not a finite number");
  ExpectError(Edit("backend: v4l2\n    params: {device: /dev/video0}",
                   "backend: sim\n    params: {preset: rig3, fps: -1e999}"),
              "cameras[0].params.fps", "out of the range");
  ExpectError(Append("    pool_frames: 99999999999999999999\n"), "cameras[0].pool_frames",
              "out of range");
  // A deadline in ms whose ns count would overflow int64 is out of range, not wrapped.
  ExpectError(Append("frame_sets: {deadline_ms: 1e300}\n"), "frame_sets.deadline_ms", "must be in");
}

TEST_F(DaemonConfigTest, OutOfRangeValuesAreRefused) {
  ExpectError(Append("frame_sets: {tolerance_fraction: 0.5}\n"), "frame_sets.tolerance_fraction",
              "in (0, 0.5)");
  ExpectError(Append("tracker: {outlier_px: -2}\n"), "tracker.outlier_px", "> 0 (px)");
  ExpectError(Append("threads: 257\n"), "threads", "0..256");
  ExpectError(Edit("backend: v4l2\n    params: {device: /dev/video0}",
                   "backend: aravis\n    params: {serial: s, gain: -3}"),
              "cameras[0].params.gain", ">= 0 (dB)");
  ExpectError(Edit("backend: v4l2\n    params: {device: /dev/video0}",
                   "backend: sim\n    params: {preset: rig3, seed: -1}"),
              "cameras[0].params.seed", ">= 0");
  // A huge rate made a 0 ns frame period.
  ExpectError(Edit("backend: v4l2\n    params: {device: /dev/video0}",
                   "backend: sim\n    params: {preset: rig3, fps: 1e308}"),
              "cameras[0].params.fps", "must be in [0, 10000] (Hz; 0 = the scene's rate)");
  dir_.Write("rec/x", "");
  ExpectError(Edit("backend: v4l2\n    params: {device: /dev/video0}",
                   "backend: replay\n    params: {path: rec, fps: 1e9}"),
              "cameras[0].params.fps", "must be in (0, 10000] (Hz)");
}

// The free-running backends' keys: values land in the options, the size defaults to the
// calibration's and must equal it, the cameras share one fps.
TEST_F(DaemonConfigTest, SectionsAreTheCoreOptions) {
  auto r =
      Read(Append("tracker: {loss: none, loss_px: 1.25, outlier_px: 3}\n"
                  "frame_sets: {deadline_ms: 12.5}\n"
                  "detector: {full_frame_every_n: 4, refine_tracked: false}\n"));
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->tracker.loss, RobustLoss::kNone);
  EXPECT_EQ(r->tracker.loss_px, 1.25);
  EXPECT_EQ(r->tracker.outlier_px, 3.0);
  EXPECT_EQ(r->frame_sets.deadline_ns, 12'500'000);
  EXPECT_EQ(r->detector.tracking.full_frame_every_n, 4);
  EXPECT_FALSE(r->detector.tracking.refine_tracked);
  auto d = Read(kMinimal);
  ASSERT_TRUE(d.ok()) << d.error().message;
  const TrackerOptions t;
  const capture::FrameSetAssemblerOptions f;
  const TrackingDetectorOptions td;
  EXPECT_EQ(d->tracker.loss, t.loss);
  EXPECT_EQ(d->tracker.loss_px, t.loss_px);
  EXPECT_EQ(d->tracker.outlier_px, t.outlier_px);
  EXPECT_EQ(d->tracker.lost_after_frames, t.lost_after_frames);
  EXPECT_EQ(d->frame_sets.deadline_ns, f.deadline_ns);
  EXPECT_EQ(d->frame_sets.tolerance_fraction, f.tolerance_fraction);
  EXPECT_EQ(d->detector.tracking.full_frame_every_n, td.full_frame_every_n);
  EXPECT_EQ(d->detector.tracking.refine_tracked, td.refine_tracked);
}

// tracker.bump_detector (docs/daemon.md, "Bumped cameras"): the keys are BumpDetectorOptions'
// fields, defaults from the core struct, Check()'s errors at the key.
TEST_F(DaemonConfigTest, BumpDetectorKeys) {
  auto r = Read(Append(
      "tracker: {bump_detector: {enabled: false, warmup_samples: 60, drift: 1.5, threshold: 30, "
      "max_increment: 3, clear_after_s: 5, min_baseline_px: 0.2, max_baseline_px: 2, "
      "baseline_time_s: 120, current_time_s: 0.5}}\n"
      "lcm: {camera_health_channel: HEALTH}\n"));
  ASSERT_TRUE(r.ok()) << r.error().message;
  const BumpDetectorOptions& b = r->tracker.bump_detector;
  EXPECT_FALSE(b.enabled);
  EXPECT_EQ(b.warmup_samples, 60);
  EXPECT_EQ(b.drift, 1.5);
  EXPECT_EQ(b.threshold, 30.0);
  EXPECT_EQ(b.max_increment, 3.0);
  EXPECT_EQ(b.clear_after_s, 5.0);
  EXPECT_EQ(b.min_baseline_px, 0.2);
  EXPECT_EQ(b.max_baseline_px, 2.0);
  EXPECT_EQ(b.baseline_time_s, 120.0);
  EXPECT_EQ(b.current_time_s, 0.5);
  EXPECT_EQ(r->lcm.camera_health_channel, "HEALTH");
  auto d = Read(kMinimal);
  ASSERT_TRUE(d.ok()) << d.error().message;
  EXPECT_TRUE(d->tracker.bump_detector.enabled);
  EXPECT_EQ(d->tracker.bump_detector.threshold, BumpDetectorOptions().threshold);
  EXPECT_EQ(d->lcm.camera_health_channel, "MCTRACK_CAMERA_HEALTH");
  ExpectError(Append("tracker: {bump_detector: {threshold: 0}}\n"),
              "tracker.bump_detector.threshold", "> 0");
  ExpectError(Append("tracker: {bump_detector: {min_baseline_px: 1, max_baseline_px: 0.5}}\n"),
              "tracker", "bump_detector.max_baseline_px must be >= min_baseline_px");
  ExpectError(Append("tracker: {bump_detector: {window: 3}}\n"), "tracker.bump_detector.window",
              "unknown key");
}

// tracker.auto_heal (docs/daemon.md, "Auto-heal"): TrackerOptions::auto_heal, off by
// default; it heals what the detector finds, so not without it.
TEST_F(DaemonConfigTest, AutoHealKey) {
  auto d = Read(kMinimal);
  ASSERT_TRUE(d.ok()) << d.error().message;
  EXPECT_FALSE(d->tracker.auto_heal);
  auto r = Read(Append("tracker: {auto_heal: true}\n"));
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_TRUE(r->tracker.auto_heal);
  ExpectError(Append("tracker: {auto_heal: true, bump_detector: {enabled: false}}\n"),
              "tracker.auto_heal", "needs tracker.bump_detector.enabled");
  ExpectError(Append("tracker: {auto_heal: 2}\n"), "tracker.auto_heal", "");
}

// `mctrack listen --config`: the same lcm table; the rest of the file is not read, but it must
// be YAML without duplicate keys.
TEST_F(DaemonConfigTest, ListenReadsTheLcmSection) {
  const std::string path = dir_.Write(
      "listen.yaml",
      "calibration: not/here.yaml\nlcm: {url: 'udpm://239.1.2.3:7000', status_channel: S}\n"
      "objects: [a, b]\n");
  auto r = ReadLcmSection(path);
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->lcm.url, "udpm://239.1.2.3:7000");
  EXPECT_EQ(r->lcm.status_channel, "S");
  EXPECT_EQ(r->objects, (std::vector<std::string>{"a", "b"}));
  // The calibration as mctrackd resolves it (against the config's folder), and the camera ids
  // (`mctrack recalibrate --install`).
  EXPECT_EQ(r->calibration_path, dir_.path() + "/not/here.yaml");
  EXPECT_TRUE(r->camera_ids.empty());
  auto abs = ReadLcmSection(
      dir_.Write("abs.yaml",
                 "calibration: /etc/x.yaml\ncameras:\n  - {id: c1, backend: sim}\n  - {id: c2}\n"));
  ASSERT_TRUE(abs.ok()) << abs.error().message;
  EXPECT_EQ(abs->calibration_path, "/etc/x.yaml");
  EXPECT_EQ(abs->camera_ids, (std::vector<std::string>{"c1", "c2"}));
  auto fails = [&](const std::string& text, const std::string& want) {
    auto e = ReadLcmSection(dir_.Write("listen.yaml", text));
    ASSERT_FALSE(e.ok()) << text;
    EXPECT_EQ(e.error().message.rfind(path + ":", 0), 0u) << e.error().message;
    EXPECT_NE(e.error().message.find(want), std::string::npos) << e.error().message;
  };
  fails("lcm:\n  url: 'udpm://239.1.2.3:7000'\n  url: 'udpm://239.9.9.9:7000'\n",
        ":3: lcm.url: duplicate key");
  fails("lcm: {status_channel: A}\nlcm: {status_channel: B}\n", ":2: lcm: duplicate key");
  fails("lcm: {channel: A}\n", ":1: lcm.channel: unknown key");
  fails("lcm: {publish_detections: perhaps}\n", "lcm.publish_detections: must be true or false");
  fails("lcm: {url: 'tcp://x'}\n", ":1: lcm.url: 'tcp://x': unsupported scheme");
  fails("objects: [a, [b]]\n", "objects[1]: must be a string");
  fails("cameras: {x: 1, x: 2}\n", "cameras.x: duplicate key");
}

}  // namespace
}  // namespace mct

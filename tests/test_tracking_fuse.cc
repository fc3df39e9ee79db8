// Scale-out (docs/scale-out.md): what a fusion node (role fuse) tracks from is what a detection
// node sent. A camera frame's detections go through node_detections_t (daemon/node_messages.h:
// stamps onto CLOCK_REALTIME, LCM encoding, decoding, back onto the receiver's monotonic clock)
// unchanged: the fused tracker gives bit for bit the poses the single-host tracker (role all)
// gives on the same synthetic rig, and malformed messages are refused. The predictions sent back
// (marker_predictions_t) keep their values too.
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>
#include <random>
#include <thread>

#include <gtest/gtest.h>

#include "core/base/clock.h"
#include "core/tracking/multi_tracker.h"
#include "daemon/node_clock.h"
#include "daemon/node_messages.h"
#include "daemon/ptp_client.h"
#include "tests/support/tracking_synth.h"

namespace mct::daemon {
namespace {

constexpr int64_t kFrameNs = 16'666'667;  // 60 Hz

// d -> message (node clock: realtime = mono + node_offset) -> bytes -> message -> item on the
// receiver (its realtime = mono + fuse_offset).
CameraDetections ThroughTheWire(const CameraDetections& d, int64_t node_offset, int64_t fuse_offset,
                                int64_t received_ns) {
  const std::string node = "hall-a", cal = "86d1d27f48b3647d", cam = "cam3";
  NodeStamp stamp{&node, &cal, &cam, node_offset};
  mctrack::node_detections_t m;
  ToNodeDetections(d, stamp, &m);
  std::vector<uint8_t> bytes(m.getEncodedSize());
  EXPECT_EQ(m.encode(bytes.data(), 0, static_cast<int>(bytes.size())),
            static_cast<int>(bytes.size()));
  mctrack::node_detections_t back;
  EXPECT_TRUE(DecodeNodeDetections(bytes.data(), static_cast<int>(bytes.size()), &back));
  EXPECT_EQ(back.node_id, node);
  EXPECT_EQ(back.calibration_id, cal);
  EXPECT_EQ(back.camera_id, cam);
  EXPECT_EQ(back.trigger_realtime_ns, d.trigger_ns + node_offset);
  EXPECT_EQ(back.utime, (d.trigger_ns + node_offset) / 1000);
  CameraDetections out;
  EXPECT_TRUE(FromNodeDetections(back, d.camera, fuse_offset, received_ns, &out));
  return out;
}

TEST(NodeDetections, RoundTripKeepsEveryValue) {
  CameraDetections d;
  d.camera = 2;
  d.sequence = 4294967301ULL;
  d.source_frame = 17;
  d.trigger_ns = 1'000'000'123'456'789;
  d.arrival_ns = d.trigger_ns + 2'345'678;
  d.detect_done_ns = d.arrival_ns + 3'000'001;
  d.full_frame = false;
  MarkerObservation a, b;
  a.id = 3;
  b.id = 49;
  for (int k = 0; k < 4; ++k) {
    a.corners[k] = {100.0 + 1.0 / 3.0 + k, 200.25 - std::ldexp(1.0, -40) * k};
    b.corners[k] = {-0.5 + 1e-12 * k, 1279.999999999 - k};
  }
  d.markers = {a, b};
  const int64_t node_off = 1'767'225'600'000'000'000LL, received = d.detect_done_ns + 400'000;
  // Same clocks on both hosts: every stamp comes back as it was.
  const CameraDetections same = ThroughTheWire(d, node_off, node_off, received);
  EXPECT_EQ(same.camera, 2);
  EXPECT_EQ(same.sequence, d.sequence);
  EXPECT_EQ(same.source_frame, 17);
  EXPECT_EQ(same.trigger_ns, d.trigger_ns);
  EXPECT_EQ(same.arrival_ns, d.arrival_ns);
  EXPECT_EQ(same.detect_done_ns, received);  // for the tracker: there from reception on
  EXPECT_FALSE(same.full_frame);
  ASSERT_EQ(same.markers.size(), 2u);
  for (size_t j = 0; j < 2; ++j) {
    EXPECT_EQ(same.markers[j].id, d.markers[j].id);
    for (int k = 0; k < 4; ++k) EXPECT_EQ(same.markers[j].corners[k], d.markers[j].corners[k]);
  }
  EXPECT_TRUE(same.hypotheses.empty());  // the fusion node's tracker solves its own
  // A fusion host whose realtime clock is 3 ms ahead of the node's sees the trigger 3 ms early.
  const CameraDetections ahead = ThroughTheWire(d, node_off, node_off + 3'000'000, received);
  EXPECT_EQ(ahead.trigger_ns, d.trigger_ns - 3'000'000);
  // No marker: still a message (the node is alive), decoded to an empty frame.
  d.markers.clear();
  EXPECT_TRUE(ThroughTheWire(d, node_off, node_off, received).markers.empty());
}

TEST(NodeDetections, MalformedMessagesAreRefused) {
  mctrack::node_detections_t m;
  m.frame_seq = 1;
  m.num_markers = 1;
  m.marker_ids = {3};
  m.corners = {std::vector<double>(8, 10.0)};
  CameraDetections out;
  EXPECT_TRUE(FromNodeDetections(m, 0, 0, 0, &out));
  m.corners[0][5] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(FromNodeDetections(m, 0, 0, 0, &out));
  m.corners[0][5] = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(FromNodeDetections(m, 0, 0, 0, &out));
  m.corners[0][5] = 1.0;
  m.num_markers = 2;  // more than the lists hold
  EXPECT_FALSE(FromNodeDetections(m, 0, 0, 0, &out));
  m.num_markers = 1;
  m.frame_seq = -1;
  EXPECT_FALSE(FromNodeDetections(m, 0, 0, 0, &out));
}

// The fusion node's predictions for a received camera reach the detection node as they were
// made (ids, corners, precise flags), their frame time moved between the hosts' clocks.
TEST(MarkerPredictions, RoundTripKeepsEveryValue) {
  std::vector<PredictedQuad> quads(2);
  quads[0].id = 7;
  quads[0].precise = true;
  quads[1].id = 49;
  quads[1].precise = false;
  for (int k = 0; k < 4; ++k) {
    quads[0].corners[k] = {10.0 + k / 3.0, 20.5 - k};
    quads[1].corners[k] = {-0.25 * k, 1e-300 + k};
  }
  const std::string node = "fusion", cal = "86d1d27f48b3647d", cam = "cam3";
  const int64_t off = 1'767'225'600'000'000'000LL, for_t = 2'000'000'033'333'333LL;
  mctrack::marker_predictions_t m;
  ToMarkerPredictions(quads, for_t, NodeStamp{&node, &cal, &cam, off}, &m);
  EXPECT_EQ(m.for_trigger_realtime_ns, for_t + off);
  std::vector<uint8_t> bytes(m.getEncodedSize());
  ASSERT_EQ(m.encode(bytes.data(), 0, static_cast<int>(bytes.size())),
            static_cast<int>(bytes.size()));
  mctrack::marker_predictions_t back;
  ASSERT_TRUE(DecodeMarkerPredictions(bytes.data(), static_cast<int>(bytes.size()), &back));
  EXPECT_EQ(back.camera_id, cam);
  EXPECT_EQ(back.calibration_id, cal);
  std::vector<PredictedQuad> got;
  int64_t got_t = 0;
  // The detection host's realtime clock 1 ms behind the fusion node's.
  ASSERT_TRUE(FromMarkerPredictions(back, off - 1'000'000, &got, &got_t));
  EXPECT_EQ(got_t, for_t + 1'000'000);
  ASSERT_EQ(got.size(), 2u);
  for (size_t j = 0; j < 2; ++j) {
    EXPECT_EQ(got[j].id, quads[j].id);
    EXPECT_EQ(got[j].precise, quads[j].precise);
    for (int k = 0; k < 4; ++k) EXPECT_EQ(got[j].corners[k], quads[j].corners[k]);
  }
  // Nothing predicted is a message too (search the full frame); malformed ones are refused.
  ToMarkerPredictions({}, for_t, NodeStamp{&node, &cal, &cam, off}, &m);
  EXPECT_EQ(m.num_markers, 0);
  EXPECT_TRUE(FromMarkerPredictions(m, off, &got, &got_t));
  EXPECT_TRUE(got.empty());
  back.corners[1][3] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(FromMarkerPredictions(back, off, &got, &got_t));
  back.num_markers = 3;
  EXPECT_FALSE(FromMarkerPredictions(back, off, &got, &got_t));
}

// Role all vs role fuse on the same rig and noise: the fused tracker, fed every camera's
// detections through the wire (as if each camera were on its own detection node), tracks the
// same poses exactly, frame by frame, through a cold start and 120 warm starts.
TEST(NodeDetections, FusedPosesEqualSingleHostPoses) {
  synth::TrackingSynthOptions so;
  so.num_objects = 2;
  const synth::TrackingRig rig = synth::MakeTrackingRig(so);
  auto single = MultiObjectTracker::Create(rig.calibration, {});
  auto fused = MultiObjectTracker::Create(rig.calibration, {});
  ASSERT_TRUE(single.ok() && fused.ok());
  std::mt19937_64 rng(5);
  const int64_t off = 1'767'225'600'000'000'000LL;
  std::vector<TrackSummary> a, b;
  int tracked = 0;
  for (int f = 0; f < 121; ++f) {
    const int64_t t = 5'000'000'000 + f * kFrameNs;
    std::vector<Rigid3d> truth;
    for (int o = 0; o < so.num_objects; ++o) truth.push_back(synth::TruthPose(rig, o, t * 1e-9));
    const synth::PerCamera dets = synth::Render(rig, truth, 0.2, &rng);
    synth::PerCamera received(dets.size());
    for (size_t c = 0; c < dets.size(); ++c) {
      CameraDetections d;
      d.camera = static_cast<int>(c);
      d.sequence = static_cast<uint64_t>(f);
      d.trigger_ns = t;
      d.arrival_ns = t + 1'000'000;
      d.detect_done_ns = t + 3'000'000;
      d.markers = dets[c];
      CameraDetections r = ThroughTheWire(d, off, off, t + 4'000'000);
      ASSERT_EQ(r.trigger_ns, t);
      received[c] = r.markers;
    }
    single->Track(dets, t, &a);
    fused->Track(received, t, &b);
    ASSERT_EQ(a.size(), b.size());
    for (size_t i = 0; i < a.size(); ++i) {
      ASSERT_EQ(a[i].has_pose, b[i].has_pose) << "frame " << f << " object " << i;
      tracked += a[i].has_pose;
      if (!a[i].has_pose) continue;
      EXPECT_EQ(a[i].rig_from_object.translation, b[i].rig_from_object.translation);
      EXPECT_EQ(a[i].rig_from_object.rotation.coeffs(), b[i].rig_from_object.rotation.coeffs());
      EXPECT_EQ(a[i].rms_px, b[i].rms_px);
    }
  }
  EXPECT_GE(tracked, 2 * 115);  // the comparison is over poses, not empty summaries
}

}  // namespace
}  // namespace mct::daemon

// ptp4l's management protocol (daemon/ptp_client.h) against a fake management socket: a thread
// answers each GET as ptp4l does (the request's header back with action RESPONSE, the data
// field of the asked id), built here byte by byte from IEEE 1588's layout.
namespace {

void Put(std::vector<uint8_t>* b, size_t at, uint64_t v, int bytes) {
  for (int i = 0; i < bytes; ++i) (*b)[at + i] = static_cast<uint8_t>(v >> (8 * (bytes - 1 - i)));
}

struct FakePtp4l {
  std::string path;
  int fd = -1;
  std::thread thread;
  bool error_status = false;  // answer MANAGEMENT_ERROR_STATUS NOT_SUPPORTED instead
  explicit FakePtp4l(bool error) : error_status(error) {
    path = ::testing::TempDir() + "/fake_ptp4l." + std::to_string(getpid());
    unlink(path.c_str());
    fd = socket(AF_UNIX, SOCK_DGRAM, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::snprintf(a.sun_path, sizeof(a.sun_path), "%s", path.c_str());
    EXPECT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)), 0);
    thread = std::thread([this] { Serve(error_status ? 1 : 3); });  // one error ends a Read
  }
  ~FakePtp4l() {
    thread.join();
    close(fd);
    unlink(path.c_str());
  }
  void Serve(int n) {
    for (int k = 0; k < n; ++k) {
      uint8_t req[1500];
      sockaddr_un from{};
      socklen_t len = sizeof(from);
      pollfd p{fd, POLLIN, 0};
      if (poll(&p, 1, 2000) <= 0) return;
      const ssize_t got =
          recvfrom(fd, req, sizeof(req), 0, reinterpret_cast<sockaddr*>(&from), &len);
      if (got < 54 || (req[0] & 0x0f) != 0x0d || req[46] != 0) return;  // a GET management
      const uint16_t id = static_cast<uint16_t>(req[52] << 8 | req[53]);
      std::vector<uint8_t> data;
      if (id == mct::daemon::kPtpTimeStatusNp) {
        data.assign(50, 0);
        Put(&data, 0, static_cast<uint64_t>(int64_t{-1234}), 8);  // master_offset
        Put(&data, 8, 5'000'000'000'000'000'000ULL, 8);           // ingress_time
        Put(&data, 38, 1, 4);                                     // gmPresent
        for (int i = 0; i < 8; ++i) data[42 + i] = static_cast<uint8_t>(0xa0 + i);
      } else if (id == mct::daemon::kPtpPortDataSet) {
        data.assign(26, 0);
        data[10] = 9;  // SLAVE
      } else {
        data.assign(18, 0);
        Put(&data, 10, uint64_t{2169} << 16, 8);  // meanPathDelay, ns * 2^16
      }
      std::vector<uint8_t> resp(req, req + 48);
      resp[46] = 2;  // RESPONSE
      if (error_status) {
        resp.resize(48 + 12, 0);
        Put(&resp, 48, 0x0002, 2);  // MANAGEMENT_ERROR_STATUS
        Put(&resp, 50, 8, 2);
        Put(&resp, 52, 0x0006, 2);  // NOT_SUPPORTED
        Put(&resp, 54, id, 2);
      } else {
        resp.resize(48 + 6 + data.size(), 0);
        Put(&resp, 48, 0x0001, 2);
        Put(&resp, 50, 2 + data.size(), 2);
        Put(&resp, 52, id, 2);
        std::copy(data.begin(), data.end(), resp.begin() + 54);
      }
      Put(&resp, 2, resp.size(), 2);
      sendto(fd, resp.data(), resp.size(), 0, reinterpret_cast<sockaddr*>(&from), len);
    }
  }
};

}  // namespace

TEST(PtpClient, ReadsPtp4lsFiguresFromItsManagementSocket) {
  FakePtp4l fake(false);
  auto client = mct::daemon::PtpClient::Open(fake.path);
  ASSERT_TRUE(client.ok()) << client.error().message;
  auto r = (*client)->Read(1000);
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->master_offset_ns, -1234);
  EXPECT_EQ(r->ingress_time_ns, 5'000'000'000'000'000'000LL);
  EXPECT_TRUE(r->gm_present);
  EXPECT_EQ(r->gm_identity, "a0a1a2.a3a4.a5a6a7");
  EXPECT_EQ(r->port_state, 9);
  EXPECT_EQ(r->mean_path_delay_ns, 2169);
}

TEST(PtpClient, ErrorStatusAndMissingServerAreErrors) {
  {
    FakePtp4l fake(true);
    auto client = mct::daemon::PtpClient::Open(fake.path);
    ASSERT_TRUE(client.ok());
    auto r = (*client)->Read(1000);
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.error().message.find("NOT_SUPPORTED"), std::string::npos) << r.error().message;
  }
  auto client = mct::daemon::PtpClient::Open(::testing::TempDir() + "/no_ptp4l_here");
  ASSERT_TRUE(client.ok());
  auto r = (*client)->Read(100);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("is ptp4l running"), std::string::npos) << r.error().message;
  // A response to another request (wrong sequence) or a short message is refused.
  const std::vector<uint8_t> get = mct::daemon::PtpManagementGet(0xC000, 7, 0);
  EXPECT_FALSE(mct::daemon::PtpManagementData(get.data(), 20, 0xC000, 7).ok());
  EXPECT_FALSE(mct::daemon::PtpManagementData(get.data(), get.size(), 0xC000, 8).ok());
  EXPECT_FALSE(mct::daemon::PtpManagementData(get.data(), get.size(), 0xC000, 7).ok());  // a GET
}

// The node's reading (ClockMonitor, its worker thread) and the fusion node's view of the peers'
// reports (PeerClocks): what node_clock_t and the status line carry.
TEST(NodeClock, MonitorReportsPtp4lsReadingOrWhyNot) {
  using mct::daemon::ClockMonitor;
  FakePtp4l fake(false);
  mct::daemon::ClockMonitorOptions o;
  o.ptp_socket = fake.path;
  ClockMonitor monitor(o);
  monitor.Start();  // the first reading at once
  mctrack::node_clock_t m{};
  for (int i = 0; i < 200 && !m.valid; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    m = mctrack::node_clock_t{};
    monitor.Fill(mct::MonotonicNowNs(), &m);
  }
  monitor.Stop();
  EXPECT_TRUE(m.valid) << m.error;
  EXPECT_EQ(m.source, mctrack::node_clock_t::SOURCE_PTP4L);
  EXPECT_EQ(m.offset_from_master_ns, -1234);
  EXPECT_EQ(m.mean_path_delay_ns, 2169);
  EXPECT_EQ(m.port_state, 9);
  EXPECT_EQ(m.gm_identity, "a0a1a2.a3a4.a5a6a7");
  EXPECT_EQ(monitor.ValidOffsetNs(mct::MonotonicNowNs()), -1234);

  o.ptp_socket = ::testing::TempDir() + "/no_ptp4l_here";
  ClockMonitor missing(o);
  missing.Start();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  missing.Stop();
  mctrack::node_clock_t n{};
  missing.Fill(mct::MonotonicNowNs(), &n);
  EXPECT_FALSE(n.valid);
  EXPECT_NE(n.error.find("is ptp4l running"), std::string::npos) << n.error;
  EXPECT_FALSE(missing.ValidOffsetNs(mct::MonotonicNowNs()).has_value());
}

TEST(NodeClock, PeerReportsAreShownFlaggedAndComparedWithTheEstimate) {
  const int64_t tolerance = 8'000'000;
  mct::daemon::PeerClocks peers("fusion", tolerance, [](const std::string& id) {
    return id == "a" ? -0.1 : id == "b" ? 0.05 : NAN;  // one-way estimates, ms
  });
  peers.SetOwnOffset([] { return std::optional<int64_t>(200); });
  auto deliver = [&peers](const std::string& id, int64_t offset_ns, int8_t port_state) {
    mctrack::node_clock_t m{};
    m.node_id = id;
    m.source = mctrack::node_clock_t::SOURCE_PTP4L;
    m.valid = true;
    m.offset_from_master_ns = offset_ns;
    m.port_state = port_state;
    std::vector<uint8_t> buf(m.getEncodedSize());
    m.encode(buf.data(), 0, static_cast<int>(buf.size()));
    lcm::ReceiveBuffer rb{buf.data(), static_cast<uint32_t>(buf.size()), 0};
    peers.Handle(&rb, "MCTRACK_NODE_CLOCK");
  };
  deliver("a", -350, 9);        // locked, agrees with its estimate
  deliver("b", 12'000'000, 8);  // 12 ms: beyond the 8 ms tolerance, and not what is measured
  deliver("fusion", 999, 9);    // this node's own message, looped back: not a peer
  const std::string text = peers.Supervise(mct::MonotonicNowNs());
  EXPECT_NE(text.find("clock a: ptp -350 ns, one-way -0.10 ms"), std::string::npos) << text;
  EXPECT_NE(text.find("clock b: ptp +12.00 ms UNCALIBRATED BEYOND TOLERANCE, one-way +0.05 ms "
                      "DISAGREE"),
            std::string::npos)
      << text;
  EXPECT_EQ(text.find("fusion"), std::string::npos) << text;
  mctrack::node_clock_t out{};
  peers.FillPeers(mct::MonotonicNowNs(), &out);
  ASSERT_EQ(out.num_peers, 2);
  EXPECT_EQ(out.peer_ids[1], "b");
  EXPECT_FALSE(out.peer_beyond_tolerance[0]);
  EXPECT_TRUE(out.peer_beyond_tolerance[1]);
  EXPECT_EQ(out.peer_offset_from_master_ns[1], 12'000'000);
  EXPECT_FLOAT_EQ(out.peer_estimate_ms[0], -0.1f);
}

#include "daemon/ptp_client.h"

#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include <fmt/format.h>

#include "core/base/clock.h"

namespace mct::daemon {
namespace {

// IEEE 1588-2008 clause 15: a 34-byte common header, then the management message's target port
// identity (10), starting and remaining boundary hops (1 + 1), action (1) and a reserved byte,
// then one TLV: type (2), length (2, of what follows), management id (2), data.
constexpr size_t kHeader = 34;
constexpr size_t kTlv = kHeader + 14;  // 48
constexpr uint8_t kManagementMessage = 0x0d;
constexpr uint8_t kActionGet = 0, kActionResponse = 2;
constexpr uint16_t kTlvManagement = 0x0001, kTlvManagementErrorStatus = 0x0002;

void Put16(std::vector<uint8_t>* b, size_t at, uint16_t v) {
  (*b)[at] = static_cast<uint8_t>(v >> 8);
  (*b)[at + 1] = static_cast<uint8_t>(v);
}
uint16_t Get16(const uint8_t* p) { return static_cast<uint16_t>(p[0] << 8 | p[1]); }
uint64_t Get64(const uint8_t* p) {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v = v << 8 | p[i];
  return v;
}

const char* ErrorName(uint16_t e) {
  switch (e) {
    case 0x0001:
      return "RESPONSE_TOO_BIG";
    case 0x0002:
      return "NO_SUCH_ID";
    case 0x0003:
      return "WRONG_LENGTH";
    case 0x0004:
      return "WRONG_VALUE";
    case 0x0005:
      return "NOT_SETABLE";
    case 0x0006:
      return "NOT_SUPPORTED";
    default:
      return "GENERAL_ERROR";
  }
}

}  // namespace

std::vector<uint8_t> PtpManagementGet(uint16_t id, uint16_t seq, uint8_t domain) {
  std::vector<uint8_t> b(kTlv + 6, 0);
  b[0] = kManagementMessage;  // transportSpecific 0
  b[1] = 2;                   // PTP version 2
  Put16(&b, 2, static_cast<uint16_t>(b.size()));
  b[4] = domain;
  // sourcePortIdentity (20..29): clock identity 0 and our pid as the port number, as pmc does.
  Put16(&b, 28, static_cast<uint16_t>(getpid()));
  Put16(&b, 30, seq);
  b[32] = 0x04;                        // controlField: management
  b[33] = 0x7f;                        // logMessageInterval: none
  std::memset(&b[kHeader], 0xff, 10);  // target: every clock, every port
  b[44] = 0;                           // startingBoundaryHops 0 (pmc -b 0: the local ptp4l)
  b[45] = 0;
  b[46] = kActionGet;
  Put16(&b, kTlv, kTlvManagement);
  Put16(&b, kTlv + 2, 2);  // just the id: an empty data field (pmc -z; ptp4l accepts both)
  Put16(&b, kTlv + 4, id);
  return b;
}

Result<std::vector<uint8_t>> PtpManagementData(const uint8_t* msg, size_t size, uint16_t id,
                                               uint16_t seq) {
  if (size < kTlv + 6) return MakeError(fmt::format("a {}-byte message is too short", size));
  if ((msg[0] & 0x0f) != kManagementMessage || (msg[1] & 0x0f) != 2)
    return MakeError("not a PTP v2 management message");
  if (Get16(msg + 30) != seq) return MakeError("an answer to another request");
  if ((msg[46] & 0x0f) != kActionResponse) return MakeError("not a RESPONSE");
  const size_t length = Get16(msg + 2);
  const uint16_t type = Get16(msg + kTlv), tlv_len = Get16(msg + kTlv + 2);
  if (length > size || kTlv + 4 + tlv_len > length || tlv_len < 2)
    return MakeError("a TLV longer than the message");
  if (type == kTlvManagementErrorStatus)
    return MakeError(
        fmt::format("ptp4l answered {} for id 0x{:04x}", ErrorName(Get16(msg + kTlv + 4)), id));
  if (type != kTlvManagement) return MakeError(fmt::format("TLV type {} is not MANAGEMENT", type));
  if (Get16(msg + kTlv + 4) != id) return MakeError("the answer is for another management id");
  return std::vector<uint8_t>(msg + kTlv + 6, msg + kTlv + 4 + tlv_len);
}

bool ParseTimeStatusNp(const std::vector<uint8_t>& d, PtpReading* r) {
  // master_offset (8), ingress_time (8), cumulativeScaledRateOffset (4),
  // scaledLastGmPhaseChange (4), gmTimeBaseIndicator (2), lastGmPhaseChange (12),
  // gmPresent (4), gmIdentity (8).
  if (d.size() < 50) return false;
  r->master_offset_ns = static_cast<int64_t>(Get64(&d[0]));
  r->ingress_time_ns = static_cast<int64_t>(Get64(&d[8]));
  r->gm_present = (d[38] | d[39] | d[40] | d[41]) != 0;
  r->gm_identity = fmt::format("{:02x}{:02x}{:02x}.{:02x}{:02x}.{:02x}{:02x}{:02x}", d[42], d[43],
                               d[44], d[45], d[46], d[47], d[48], d[49]);
  return true;
}

bool ParsePortDataSet(const std::vector<uint8_t>& d, PtpReading* r) {
  if (d.size() < 11) return false;  // portIdentity (10), portState (1), ...
  r->port_state = d[10];
  return true;
}

bool ParseCurrentDataSet(const std::vector<uint8_t>& d, PtpReading* r) {
  // stepsRemoved (2), offsetFromMaster (8), meanPathDelay (8): TimeIntervals, ns * 2^16.
  if (d.size() < 18) return false;
  r->mean_path_delay_ns = static_cast<int64_t>(Get64(&d[10])) / 65536;
  return true;
}

Result<std::unique_ptr<PtpClient>> PtpClient::Open(const std::string& server, uint8_t domain) {
  sockaddr_un probe{};
  if (server.empty() || server.size() >= sizeof(probe.sun_path))
    return MakeError("node.ptp_socket: '" + server + "' is not a usable socket path");
  std::unique_ptr<PtpClient> c(new PtpClient());
  c->server_ = server;
  c->domain_ = domain;
  c->fd_ = socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (c->fd_ < 0) return MakeError(std::string("socket: ") + std::strerror(errno));
  sockaddr_un self{};
  self.sun_family = AF_UNIX;  // address length of the family only: autobind (abstract)
  if (::bind(c->fd_, reinterpret_cast<sockaddr*>(&self), sizeof(sa_family_t)) != 0)
    return MakeError(std::string("bind: ") + std::strerror(errno));
  return c;
}

PtpClient::~PtpClient() {
  if (fd_ >= 0) close(fd_);
}

Result<std::vector<uint8_t>> PtpClient::Get(uint16_t id, int timeout_ms) {
  const uint16_t seq = seq_++;
  const std::vector<uint8_t> req = PtpManagementGet(id, seq, domain_);
  sockaddr_un to{};
  to.sun_family = AF_UNIX;
  std::memcpy(to.sun_path, server_.c_str(), server_.size());
  if (sendto(fd_, req.data(), req.size(), 0, reinterpret_cast<sockaddr*>(&to), sizeof(to)) < 0)
    return MakeError(server_ + ": " + std::strerror(errno) + " (is ptp4l running?)");
  const int64_t deadline = MonotonicNowNs() + int64_t{timeout_ms} * 1'000'000;
  uint8_t buf[1500];
  while (true) {  // answers to an earlier, timed-out request are skipped by their sequence
    const int64_t left_ms = (deadline - MonotonicNowNs()) / 1'000'000;
    pollfd p{fd_, POLLIN, 0};
    if (left_ms <= 0 || poll(&p, 1, static_cast<int>(left_ms)) <= 0)
      return MakeError(fmt::format("{}: no answer within {} ms", server_, timeout_ms));
    const ssize_t n = recv(fd_, buf, sizeof(buf), 0);
    if (n < 0) return MakeError(server_ + ": " + std::strerror(errno));
    if (n >= 32 && Get16(buf + 30) != seq) continue;
    return PtpManagementData(buf, static_cast<size_t>(n), id, seq);
  }
}

Result<PtpReading> PtpClient::Read(int timeout_ms) {
  PtpReading r;
  struct Part {
    uint16_t id;
    bool (*parse)(const std::vector<uint8_t>&, PtpReading*);
    const char* name;
  };
  for (const Part& p : {Part{kPtpTimeStatusNp, ParseTimeStatusNp, "TIME_STATUS_NP"},
                        Part{kPtpPortDataSet, ParsePortDataSet, "PORT_DATA_SET"},
                        Part{kPtpCurrentDataSet, ParseCurrentDataSet, "CURRENT_DATA_SET"}}) {
    auto data = Get(p.id, timeout_ms);
    if (!data.ok()) return data.error();
    if (!p.parse(*data, &r)) return MakeError(std::string(p.name) + ": too short an answer");
  }
  return r;
}

}  // namespace mct::daemon

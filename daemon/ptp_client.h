// A client of ptp4l's management socket (linuxptp's UDS, config uds_address, default
// /var/run/ptp4l), speaking the IEEE 1588 management protocol as `pmc -u -b 0` does: GET
// TIME_STATUS_NP (master_offset, ingress_time, gmPresent, gmIdentity), PORT_DATA_SET (portState)
// and CURRENT_DATA_SET (meanPathDelay). Why not run pmc and parse its text: no fork/exec from a
// real-time multi-threaded service, no dependency on pmc being installed or on its output
// format, and a test can stand up a fake socket that speaks the same bytes.
// Blocking: call from a worker thread (daemon/node_clock.h), never from a hot path.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/base/result.h"

namespace mct::daemon {

struct PtpReading {
  int64_t master_offset_ns = 0;
  int64_t ingress_time_ns = 0;  // ptp4l's last sync ingress time (changes with every sync)
  bool gm_present = false;
  std::string gm_identity;  // "xxxxxx.xxxx.xxxxxx"
  int port_state = 0;       // IEEE 1588 portState (9 SLAVE, 6 MASTER, 8 UNCALIBRATED, ...)
  int64_t mean_path_delay_ns = 0;
};

// The management ids used (IEEE 1588 and linuxptp's _NP ones).
inline constexpr uint16_t kPtpCurrentDataSet = 0x2001;
inline constexpr uint16_t kPtpPortDataSet = 0x2004;
inline constexpr uint16_t kPtpTimeStatusNp = 0xC000;

// A GET request for `id` (boundary hops 0, domain `domain`, empty data field), sequence `seq`.
std::vector<uint8_t> PtpManagementGet(uint16_t id, uint16_t seq, uint8_t domain);
// The data field of a RESPONSE to `id` with sequence `seq`; error on another message, a
// MANAGEMENT_ERROR_STATUS (named), a short or malformed one.
Result<std::vector<uint8_t>> PtpManagementData(const uint8_t* msg, size_t size, uint16_t id,
                                               uint16_t seq);
// Parses the three data fields into *r (false: too short).
bool ParseTimeStatusNp(const std::vector<uint8_t>& data, PtpReading* r);
bool ParsePortDataSet(const std::vector<uint8_t>& data, PtpReading* r);
bool ParseCurrentDataSet(const std::vector<uint8_t>& data, PtpReading* r);

class PtpClient {
 public:
  // server: ptp4l's uds_address. The client socket is autobound (an abstract address: ptp4l
  // answers to it, nothing is left in the filesystem; so mctrackd and ptp4l must share the network
  // namespace, as on any host). Writing to the server needs write permission on its socket file.
  static Result<std::unique_ptr<PtpClient>> Open(const std::string& server, uint8_t domain = 0);
  ~PtpClient();
  // The three GETs, each waiting up to timeout_ms for its answer.
  Result<PtpReading> Read(int timeout_ms);

 private:
  PtpClient() = default;
  Result<std::vector<uint8_t>> Get(uint16_t id, int timeout_ms);
  std::string server_;
  uint8_t domain_ = 0;
  int fd_ = -1;
  uint16_t seq_ = 0;
};

}  // namespace mct::daemon

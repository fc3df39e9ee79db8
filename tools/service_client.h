// mctrack's side of mctrackd's control socket (daemon/recorder.h has the protocol): `record`
// and `snapshot` through the running service. The service owns the cameras; it writes the
// session in its state directory and streams it here, where it is written to --out as any
// output set (config/output_set.h: staged, then renamed into place).
#pragma once

#include <string>

#include "core/base/result.h"

namespace mct::tools {

// Connects to the socket. *absent: nothing listens there (no file, or a stale socket): the
// caller may work standalone. Other errors (e.g. permission: not in the group) are returned.
Result<int> ConnectService(const std::string& socket, bool* absent);

// `recalibrate` beside a running mctrackd: when the service's control socket answers (found as
// `record` finds it: config's control.socket, else the unit's), every thread started after this
// runs at nice 10 (tools/service_yield.h), said in one line on stdout. Call it before any worker
// thread exists.
void YieldToRunningService(const std::string& config);

struct ServiceRecordArgs {
  std::string out;
  bool overwrite = false;
  double duration_s = 0.0;
  bool until_covered = false;
  int min_pair_observations = 200;
};
// Exit code: 0 recorded, 1 failed or stopped by a fault (the session is still written when the
// service sent it). Owns and closes fd.
int RecordThroughService(int fd, const ServiceRecordArgs& args);

// `snapshot camera=ID`: the picture to `out` (a PNG), the focus line on stdout. Owns fd.
int SnapshotThroughService(int fd, const std::string& camera, const std::string& out,
                           bool overwrite);

}  // namespace mct::tools

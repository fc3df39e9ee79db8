// mctrackd's local control channel (issue 11: `mctrack record` through the running service):
// a unix stream socket, normally $RUNTIME_DIRECTORY/control.sock (the unit's
// RuntimeDirectory=mctrack), mode 0660 and group-owned by the operators' group (`mctrack`), so
// only its members can connect; every connection's peer credentials (SO_PEERCRED) are checked
// again before a request is read: root, the service's own user, or a member of the group
// (primary or supplementary group of the peer's user). Never LCM: its multicast is
// unauthenticated. Protocol: one request line (at most kMaxRequestBytes, within 2 s), one or
// more reply lines written by the handler, then the server closes the connection.
// Not yet hooked into the service (daemon/service.cc): the recorder that would serve `record`
// requests is not built (docs/daemon.md, "Recording a session").
#pragma once

#include <sys/types.h>

#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <thread>

#include "core/base/result.h"

namespace mct::daemon {

struct PeerCredentials {
  pid_t pid = 0;
  uid_t uid = 0;
  gid_t gid = 0;
};

struct ControlSocketOptions {
  std::string path;               // the socket file (its folder must exist)
  std::string group = "mctrack";  // may connect and is accepted; must exist
  unsigned mode = 0660;           // of the socket file (tests widen it to reach the peer check)
  bool Check(std::string* why = nullptr) const;
};

// Whether `peer` may use the socket: root, `service_uid`, or a member of `group_gid`. On a
// refusal *why says who and why ("uid 65534 (nobody) is not in group mctrack").
bool PeerAllowed(const PeerCredentials& peer, uid_t service_uid, gid_t group_gid,
                 const std::string& group_name, std::string* why);

class ControlSocket {
 public:
  static constexpr size_t kMaxRequestBytes = 4096;
  // request line (without '\n'), the peer -> reply text (lines ending in '\n').
  using Handler = std::function<std::string(const std::string&, const PeerCredentials&)>;
  // Binds the socket (a stale socket file left by a killed service is replaced; any other file
  // there is an error), sets its mode and group, and serves connections on one thread.
  static Result<std::unique_ptr<ControlSocket>> Open(const ControlSocketOptions& options,
                                                     Handler handler);
  ~ControlSocket();  // stops the thread, removes the socket file
  ControlSocket(const ControlSocket&) = delete;
  ControlSocket& operator=(const ControlSocket&) = delete;
  uint64_t refused() const { return refused_.load(); }

 private:
  ControlSocket() = default;
  void Serve();
  void Handle(int fd);

  ControlSocketOptions options_;
  Handler handler_;
  gid_t gid_ = 0;
  int listen_fd_ = -1;
  int wake_fd_ = -1;  // eventfd: stop
  std::atomic<uint64_t> refused_{0};
  std::thread thread_;
};

}  // namespace mct::daemon

// The V4L2 backend's device seam: the six system calls it makes on a video node. The kernel's
// implementation (SystemV4l2Device) forwards to open/close/ioctl/mmap/munmap/poll; a test
// implements the same calls in process (tests/v4l2/fake_v4l2_device.h) so the whole backend runs
// against it. Errors as the system calls report them: -1 (MAP_FAILED for Mmap) and errno set.
#pragma once

#include <poll.h>
#include <sys/types.h>

#include <cstddef>
#include <memory>

namespace mct::capture {

class V4l2Device {
 public:
  virtual ~V4l2Device() = default;
  virtual int Open(const char* path, int flags) = 0;
  virtual int Close(int fd) = 0;
  virtual int Ioctl(int fd, unsigned long request, void* arg) = 0;
  virtual void* Mmap(size_t length, int prot, int flags, int fd, off_t offset) = 0;
  virtual int Munmap(void* addr, size_t length) = 0;
  virtual int Poll(struct pollfd* fds, nfds_t nfds, int timeout_ms) = 0;
};

// The kernel (one shared, stateless instance).
std::shared_ptr<V4l2Device> SystemV4l2Device();

}  // namespace mct::capture

// The kernel's V4L2 device calls (see v4l2_device.h).
#include "capture/v4l2/v4l2_device.h"

#include <fcntl.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

namespace mct::capture {
namespace {

class SystemDevice final : public V4l2Device {
 public:
  int Open(const char* path, int flags) override { return ::open(path, flags); }
  int Close(int fd) override { return ::close(fd); }
  int Ioctl(int fd, unsigned long request, void* arg) override { return ::ioctl(fd, request, arg); }
  void* Mmap(size_t length, int prot, int flags, int fd, off_t offset) override {
    return ::mmap(nullptr, length, prot, flags, fd, offset);
  }
  int Munmap(void* addr, size_t length) override { return ::munmap(addr, length); }
  int Poll(struct pollfd* fds, nfds_t nfds, int timeout_ms) override {
    return ::poll(fds, nfds, timeout_ms);
  }
};

}  // namespace

std::shared_ptr<V4l2Device> SystemV4l2Device() {
  static const std::shared_ptr<V4l2Device> device = std::make_shared<SystemDevice>();
  return device;
}

}  // namespace mct::capture

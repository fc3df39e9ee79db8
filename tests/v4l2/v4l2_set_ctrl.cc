// mct_v4l2_set_ctrl: sets V4L2 controls found by name (VIDIOC_QUERYCTRL, V4L2_CTRL_FLAG_NEXT_CTRL)
// with VIDIOC_S_CTRL. The qemu + vivid test uses it to turn on vivid's fault injection (dropped
// buffers, an ERROR buffer) before mct_v4l2_check runs; controls stay set on the device. Only
// libc: cheap to start under TCG. Usage: mct_v4l2_set_ctrl DEVICE "Control Name=VALUE"...
#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace {

// The id of the control named `name`, or 0.
unsigned FindControl(int fd, const char* name) {
  v4l2_queryctrl q{};
  q.id = V4L2_CTRL_FLAG_NEXT_CTRL;
  while (ioctl(fd, VIDIOC_QUERYCTRL, &q) == 0) {
    if (std::strncmp(reinterpret_cast<const char*>(q.name), name, sizeof q.name) == 0) return q.id;
    q.id |= V4L2_CTRL_FLAG_NEXT_CTRL;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: mct_v4l2_set_ctrl DEVICE \"Control Name=VALUE\"...\n");
    return 2;
  }
  const int fd = open(argv[1], O_RDWR);
  if (fd < 0) {
    std::fprintf(stderr, "mct_v4l2_set_ctrl: %s: cannot open: %s\n", argv[1], std::strerror(errno));
    return 1;
  }
  for (int i = 2; i < argc; ++i) {
    char* eq = std::strrchr(argv[i], '=');
    if (!eq) {
      std::fprintf(stderr, "mct_v4l2_set_ctrl: %s: not NAME=VALUE\n", argv[i]);
      return 2;
    }
    *eq = '\0';
    v4l2_control c{};
    c.id = FindControl(fd, argv[i]);
    c.value = std::atoi(eq + 1);
    if (c.id == 0 || ioctl(fd, VIDIOC_S_CTRL, &c) != 0) {
      std::fprintf(stderr, "mct_v4l2_set_ctrl: %s: control '%s': %s\n", argv[1], argv[i],
                   c.id == 0 ? "no such control" : std::strerror(errno));
      return 1;
    }
  }
  close(fd);
  return 0;
}

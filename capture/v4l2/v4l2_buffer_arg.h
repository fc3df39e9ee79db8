// The v4l2_buffer argument of QUERYBUF / QBUF / DQBUF for MMAP buffers, with its plane array
// for the multi-planar API (b.m.planes points into the object: it is neither copied nor moved).
#pragma once

#include <linux/videodev2.h>

#include <cstdint>

namespace mct::capture {

struct V4l2BufferArg {
  V4l2BufferArg(uint32_t type, bool mplane, uint32_t index = 0) {
    b.type = type;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = index;
    if (mplane) {
      b.m.planes = planes;
      b.length = VIDEO_MAX_PLANES;
    }
  }
  V4l2BufferArg(const V4l2BufferArg&) = delete;
  V4l2BufferArg& operator=(const V4l2BufferArg&) = delete;
  v4l2_buffer b{};
  v4l2_plane planes[VIDEO_MAX_PLANES]{};
};

}  // namespace mct::capture

#include "daemon/frame_trace.h"

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>

namespace mct::daemon {

FrameTrace::FrameTrace(std::string kind, std::vector<std::string> stamps,
                       std::vector<std::string> camera_ids, size_t capacity)
    : kind_(std::move(kind)),
      stamps_(std::move(stamps)),
      camera_ids_(std::move(camera_ids)),
      rows_(capacity) {
  if (stamps_.size() > kMaxStamps) stamps_.resize(kMaxStamps);
}

size_t FrameTrace::size() const {
  return std::min(next_.load(std::memory_order_relaxed), rows_.size());
}

size_t FrameTrace::dropped() const {
  const size_t n = next_.load(std::memory_order_relaxed);
  return n > rows_.size() ? n - rows_.size() : 0;
}

bool FrameTrace::Write(const std::string& path, std::string* why) const {
  std::ofstream out(path);
  out << "kind,camera,seq";
  for (const std::string& s : stamps_) out << ',' << s;
  out << '\n';
  for (size_t i = 0; i < size(); ++i) {
    const Row& r = rows_[i];
    if (!r.done.load(std::memory_order_acquire)) continue;
    out << kind_ << ','
        << (r.camera >= 0 && r.camera < static_cast<int>(camera_ids_.size()) ? camera_ids_[r.camera]
                                                                             : std::string("-"))
        << ',' << r.seq;
    for (size_t k = 0; k < stamps_.size(); ++k) out << ',' << r.t[k];
    out << '\n';
  }
  out.close();
  if (!out) {
    *why = path + ": " + std::strerror(errno);
    return false;
  }
  return true;
}

std::string FrameTrace::DirFromEnv() {
  const char* v = std::getenv("MCTRACKD_TEST_TRACE");
  return v ? std::string(v) : std::string();
}

}  // namespace mct::daemon

#include "capture/record/record_session.h"

#include <fcntl.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>

#include "capture/imageio/image_io.h"
#include "config/detections_io.h"
#include "config/image_folder.h"
#include "core/base/input_file.h"

namespace fs = std::filesystem;

namespace mct::capture {
namespace {

Status WriteAll(int fd, const std::string& text, const std::string& name) {
  size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0)
      return MakeError(name + ": " + (n < 0 ? std::strerror(errno) : "short write") +
                       (errno == ENOSPC ? " (disk full)" : ""));
    done += static_cast<size_t>(n);
  }
  return OkStatus();
}

Status WriteNewFile(const std::string& path, const std::string& text) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) return MakeError(path + ": " + std::strerror(errno));
  Status st = WriteAll(fd, text, path);
  if (::close(fd) != 0 && st.ok()) st = MakeError(path + ": " + std::strerror(errno));
  return st;
}

Result<int> OpenIndex(const std::string& path, const std::string& header) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_APPEND | O_CLOEXEC, 0644);
  if (fd < 0) return MakeError(path + ": " + std::strerror(errno));
  if (auto st = WriteAll(fd, header, path); !st.ok()) {
    ::close(fd);
    return st.error();
  }
  return fd;
}

// A PNG ends with its IEND chunk: a file cut short by a full disk (whose last buffered write
// the encoder may not check) does not.
bool EndsWithIend(const std::string& path, int64_t* size) {
  static const unsigned char kIend[12] = {0, 0, 0, 0, 'I', 'E', 'N', 'D', 0xAE, 0x42, 0x60, 0x82};
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return false;
  const off_t end = ::lseek(fd, 0, SEEK_END);
  unsigned char tail[12];
  const bool ok =
      end >= 12 && ::pread(fd, tail, 12, end - 12) == 12 && std::memcmp(tail, kIend, 12) == 0;
  ::close(fd);
  *size = end;
  return ok;
}

std::string CamerasYaml(const DetectionSession& d) {
  std::string s =
      "# mctrack record: folder k of this session -> the camera id of the config\ncameras:\n";
  for (size_t k = 0; k < d.cameras.size(); ++k)
    s += "  - {folder: " + std::to_string(k) + ", id: \"" + d.cameras[k].id + "\"}\n";
  return s;
}

}  // namespace

bool SessionWriterOptions::Check(std::string* why) const {
  if (queue_sets < 1) {
    if (why) *why = "session writer: queue_sets must be >= 1";
    return false;
  }
  if (!(free_space_margin >= 0.0)) {
    if (why) *why = "session writer: free_space_margin must be >= 0";
    return false;
  }
  return true;
}

Result<std::unique_ptr<SessionWriter>> SessionWriter::Begin(const std::string& out, bool overwrite,
                                                            const SessionHeader& header,
                                                            const SessionWriterOptions& options) {
  if (std::string why; !options.Check(&why)) return MakeError(why);
  auto set = OutputSet::Begin(out, overwrite);
  if (!set.ok()) return set.error();
  std::unique_ptr<SessionWriter> w(new SessionWriter());
  w->out_ = std::move(*set);
  w->options_ = options;
  w->detections_ = header.detections;
  w->detections_.frames.clear();
  const DetectionSession& d = w->detections_;
  std::error_code ec;
  for (size_t k = 0; k < d.cameras.size(); ++k) {
    const std::string dir = w->out_->File(std::to_string(k));
    if (!fs::create_directory(dir, ec)) return MakeError(dir + ": " + ec.message());
    Camera c = d.cameras[k];
    c.id = "cam" + std::to_string(k);  // layout A's id; cameras.yaml keeps the real one
    if (auto st = WriteCalibXml(dir + "/calib.xml", c); !st.ok()) return st.error();
  }
  if (auto st = WriteNewFile(w->out_->File("cameras.yaml"), CamerasYaml(d)); !st.ok())
    return st.error();
  const std::pair<std::string, std::string> copies[] = {
      {header.config_path, "mctrackd.yaml"}, {header.calibration_path, "calibration.yaml"}};
  for (const auto& [from, to] : copies) {
    if (from.empty()) continue;
    auto bytes = ReadInputFile(from, kMaxConfigFileBytes);
    if (!bytes.ok()) return bytes.error();
    if (auto st = WriteNewFile(w->out_->File(to), *bytes); !st.ok()) return st.error();
  }
  auto ts = OpenIndex(w->out_->File("timestamps.csv"), "frame,t_ns\n");
  if (!ts.ok()) return ts.error();
  w->fd_timestamps_ = *ts;
  auto fr = OpenIndex(w->out_->File("frames.csv"),
                      "frame,folder,camera,sequence,trigger_ns,arrival_ns,source_frame\n");
  if (!fr.ok()) return fr.error();
  w->fd_frames_ = *fr;
  auto det = OpenIndex(w->out_->File("detections.jsonl"), DetectionsHeaderLine(d) + "\n");
  if (!det.ok()) return det.error();
  w->fd_detections_ = *det;
  w->thread_ = std::thread([p = w.get()] { p->Run(); });
  return w;
}

SessionWriter::~SessionWriter() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
    queue_.clear();
  }
  cv_.notify_all();
  room_.notify_all();
  if (thread_.joinable()) thread_.join();
  for (int fd : {fd_timestamps_, fd_frames_, fd_detections_})
    if (fd >= 0) ::close(fd);
}

bool SessionWriter::Push(RecordedSet&& set, bool wait) {
  std::unique_lock<std::mutex> lock(mu_);
  if (wait)
    room_.wait(lock, [&] {
      return stopping_ || !failure_.empty() ||
             static_cast<int>(queue_.size()) < options_.queue_sets;
    });
  if (stopping_ || !failure_.empty()) return false;
  if (static_cast<int>(queue_.size()) >= options_.queue_sets) {
    ++counters_.sets_dropped;
    return false;
  }
  queue_.push_back(std::move(set));
  cv_.notify_one();
  return true;
}

std::string SessionWriter::failure() const {
  std::lock_guard<std::mutex> lock(mu_);
  return failure_;
}

SessionWriterCounters SessionWriter::counters() const {
  std::lock_guard<std::mutex> lock(mu_);
  SessionWriterCounters c = counters_;
  c.queued = static_cast<int>(queue_.size());
  return c;
}

void SessionWriter::Run() {
  for (;;) {
    RecordedSet set;
    {
      std::unique_lock<std::mutex> lock(mu_);
      cv_.wait(lock, [&] { return stopping_ || !queue_.empty(); });
      if (queue_.empty()) return;  // stopping, everything written
      set = std::move(queue_.front());
      queue_.pop_front();
    }
    room_.notify_all();
    const auto t0 = std::chrono::steady_clock::now();
    Status st = WriteSet(set);
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::lock_guard<std::mutex> lock(mu_);
    counters_.write_seconds += dt;
    if (!st.ok()) {
      failure_ = st.error().message;
      queue_.clear();  // not written: the session ends at the last complete set
      room_.notify_all();
      return;
    }
    ++counters_.sets_written;
    counters_.bytes_written += last_set_bytes_;
  }
}

Status SessionWriter::WriteSet(const RecordedSet& set) {
  int64_t raw = 0;
  for (const RecordedFrame& f : set.cameras) raw += static_cast<int64_t>(f.image.total());
  struct statvfs vfs;
  if (last_set_bytes_ > 0 && ::statvfs(out_->staging().c_str(), &vfs) == 0) {
    const double free_bytes = static_cast<double>(vfs.f_bavail) * vfs.f_frsize;
    if (free_bytes < options_.free_space_margin * last_set_bytes_) {
      char why[256];
      std::snprintf(why, sizeof(why),
                    "disk full: %.0f bytes free on %s's filesystem, less than %.1f x the last "
                    "frame set (%lld bytes)",
                    free_bytes, out_->dir().c_str(), options_.free_space_margin,
                    static_cast<long long>(last_set_bytes_));
      return MakeError(why);
    }
  }
  std::vector<std::string> written;
  auto undo = [&](const std::string& why) {
    for (const std::string& p : written) ::unlink(p.c_str());
    return MakeError(why);
  };
  int64_t bytes = 0;
  for (size_t k = 0; k < set.cameras.size(); ++k) {
    const std::string path =
        out_->File(std::to_string(k) + "/" + std::to_string(set.frame) + ".png");
    written.push_back(path);
    Status st = imageio::WriteImage(path, set.cameras[k].image);
    int64_t size = 0;
    const bool whole = st.ok() && EndsWithIend(path, &size);
    if (!whole) {
      struct statvfs v;
      const bool full = ::statvfs(out_->staging().c_str(), &v) == 0 &&
                        static_cast<double>(v.f_bavail) * v.f_frsize < 2.0 * raw;
      const std::string name = std::to_string(k) + "/" + std::to_string(set.frame) + ".png";
      // The writer's own reason (a missing image I/O plugin, EACCES, ...) is what the operator
      // needs; "cannot write" alone hid a plugin that was not installed.
      return undo(std::string(full ? "disk full" : "write failed") + " at frame set " +
                  std::to_string(set.frame) + " (" + name + ": " +
                  (st.ok() ? "the PNG is incomplete" : st.error().message) + ")");
    }
    bytes += size;
  }
  if (auto st = AppendIndex(set); !st.ok()) return undo(st.error().message);
  last_set_bytes_ = bytes;
  for (const RecordedFrame& f : set.cameras)
    if (!f.detected) {
      undetected_.push_back({set.frame, set.t_ns, {}});
      std::lock_guard<std::mutex> lock(mu_);
      ++counters_.sets_undetected;
      break;
    }
  return OkStatus();
}

// The three index files grow by one set or not at all: on a failed append each is cut back to
// its previous length (which needs no space).
Status SessionWriter::AppendIndex(const RecordedSet& set) {
  std::string frames, ts = std::to_string(set.frame) + "," + std::to_string(set.t_ns) + "\n";
  FrameSet det;
  det.frame = set.frame;
  det.t_ns = set.t_ns;
  bool detected = true;
  for (size_t k = 0; k < set.cameras.size(); ++k) {
    const capture::FrameMetadata& m = set.cameras[k].meta;
    frames += std::to_string(set.frame) + "," + std::to_string(k) + "," +
              detections_.cameras[k].id + "," + std::to_string(m.sequence) + "," +
              std::to_string(m.trigger_ns) + "," + std::to_string(m.arrival_ns) + "," +
              std::to_string(m.source_frame) + "\n";
    det.cameras.push_back(set.cameras[k].markers);
    detected = detected && set.cameras[k].detected;
  }
  // A set with a camera left undetected has no detections line (an empty list would claim that
  // camera saw no marker); `mctrack recalibrate SESSION` detects every image anyway.
  const std::string lines[3] = {ts, frames,
                                detected ? DetectionsFrameLine(detections_, det) + "\n" : ""};
  const int fds[3] = {fd_timestamps_, fd_frames_, fd_detections_};
  const char* names[3] = {"timestamps.csv", "frames.csv", "detections.jsonl"};
  off_t before[3];
  for (int i = 0; i < 3; ++i) before[i] = ::lseek(fds[i], 0, SEEK_END);
  for (int i = 0; i < 3; ++i)
    if (auto st = WriteAll(fds[i], lines[i], out_->File(names[i])); !st.ok()) {
      for (int j = 0; j <= i; ++j)
        if (::ftruncate(fds[j], before[j]) != 0) {
          // Cannot happen on a local filesystem; the index may then end mid-line.
        }
      return st;
    }
  return OkStatus();
}

// Every camera of the skipped sets is detected again from its PNG (the image written is the one
// a live detection would have seen); the file is replaced whole, through a temporary file.
Status SessionWriter::DetectSkipped(const MarkerDetector& detector) {
  const std::string path = out_->File("detections.jsonl");
  auto session = ReadDetections(path);
  if (!session.ok()) return session.error();
  for (FrameSet& f : undetected_) {
    for (size_t k = 0; k < detections_.cameras.size(); ++k) {
      auto image = imageio::ReadImageGray(
          out_->File(std::to_string(k) + "/" + std::to_string(f.frame) + ".png"));
      if (!image.ok()) return image.error();
      f.cameras.push_back(detector.Detect(*image, &detections_.cameras[k]));
    }
    session->frames.push_back(std::move(f));
  }
  std::sort(session->frames.begin(), session->frames.end(),
            [](const FrameSet& a, const FrameSet& b) { return a.frame < b.frame; });
  if (auto st = WriteDetections(path + ".tmp", *session); !st.ok()) return st;
  if (::rename((path + ".tmp").c_str(), path.c_str()) != 0)
    return MakeError(path + ": " + std::strerror(errno));
  std::lock_guard<std::mutex> lock(mu_);
  counters_.sets_detected_after = static_cast<int64_t>(undetected_.size());
  undetected_.clear();
  return OkStatus();
}

Status SessionWriter::Finish(const MarkerDetector* detector) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  cv_.notify_all();
  room_.notify_all();
  if (thread_.joinable()) thread_.join();
  for (int* fd : {&fd_timestamps_, &fd_frames_, &fd_detections_}) {
    if (*fd >= 0 && ::close(*fd) != 0) return MakeError(out_->dir() + ": " + std::strerror(errno));
    *fd = -1;
  }
  // Not after a fault (a full disk has no room for the rewrite): the lines there stay valid.
  if (detector != nullptr && !undetected_.empty() && failure().empty())
    if (auto st = DetectSkipped(*detector); !st.ok())
      return MakeError("detecting the skipped frame sets: " + st.error().message);
  return out_->Commit();
}

Result<DetectionSession> SessionHeaderFor(const Calibration& calibration,
                                          const std::vector<std::string>& camera_ids,
                                          const std::string& dictionary, double marker_size) {
  DetectionSession d;
  d.dictionary = dictionary;
  std::map<double, int> count;
  for (const RigidObject& ob : calibration.objects)
    for (const MarkerPlacement& m : ob.markers) {
      d.marker_sizes[m.id] = m.size;
      ++count[m.size];
    }
  double best = 0.0;
  int most = 0;
  for (const auto& [size, n] : count)
    if (n > most) best = size, most = n;
  d.marker_size = marker_size > 0.0 ? marker_size : best;
  if (!(d.marker_size > 0.0))
    return MakeError("the calibration lists no marker: give --marker-size (metres)");
  for (auto it = d.marker_sizes.begin(); it != d.marker_sizes.end();)
    it = it->second == d.marker_size ? d.marker_sizes.erase(it) : std::next(it);
  for (const std::string& id : camera_ids) {
    const int k = calibration.CameraIndex(id);
    if (k < 0) return MakeError("camera '" + id + "' is not in the calibration");
    d.cameras.push_back(calibration.cameras[k].camera);
  }
  return d;
}

}  // namespace mct::capture

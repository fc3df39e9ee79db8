// Discovery: slot state machine idle -> pending (detection thread, after the copy) -> running ->
// done (discovery thread, after the search) -> idle (detection thread, after taking the result).
// The state's release/acquire orders the slot's data between the two threads.
#include "daemon/discovery.h"

#include <pthread.h>
#include <sched.h>

#include <cstring>

#include <spdlog/spdlog.h>

#include "capture/source/camera_source.h"

namespace mct::daemon {

Result<std::unique_ptr<Discovery>> Discovery::Create(const MarkerDetectorOptions& markers,
                                                     const std::vector<cv::Size>& image_sizes) {
  auto det = MarkerDetector::Create(markers);
  if (!det.ok()) return det.error();
  std::unique_ptr<Discovery> d(new Discovery());
  d->detector_ = std::move(*det);
  for (const cv::Size& size : image_sizes) {
    auto slot = std::make_unique<Slot>();
    if (size.area() > 0) slot->image.create(size, CV_8UC1);
    slot->found.reserve(64);
    d->slots_.push_back(std::move(slot));
  }
  return d;
}

Discovery::~Discovery() { Stop(); }

void Discovery::Start() {
  worker_.Start(
      "mct-discovery", 0, [this] { Run(); },
      [] {
        // Only idle CPU time: the region searches and the tracker preempt it at once.
        sched_param sp{};
        if (int e = pthread_setschedparam(pthread_self(), SCHED_IDLE, &sp); e != 0)
          spdlog::warn("discovery: cannot set SCHED_IDLE: {}", std::strerror(e));
      });
}

void Discovery::Stop() { worker_.Stop(); }

bool Discovery::Submit(int camera, const cv::Mat& gray, std::shared_ptr<const RigSnapshot> rig,
                       int64_t trigger_ns) {
  Slot& s = *slots_[camera];
  if (s.state.load(std::memory_order_acquire) != kIdle) {
    s.dropped.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  gray.copyTo(s.image);  // same size as at Create: no allocation
  s.rig = std::move(rig);
  s.trigger_ns = trigger_ns;
  s.state.store(kPending, std::memory_order_release);
  worker_.Wake();  // after the store: the wake-up's run sees the slot pending
  return true;
}

bool Discovery::TakeResult(int camera, std::vector<MarkerObservation>* out, int64_t* trigger_ns) {
  Slot& s = *slots_[camera];
  if (s.state.load(std::memory_order_acquire) != kDone) return false;
  out->assign(s.found.begin(), s.found.end());
  *trigger_ns = s.trigger_ns;
  s.rig.reset();
  s.state.store(kIdle, std::memory_order_release);
  return true;
}

uint64_t Discovery::dropped(int camera) const {
  return slots_[camera]->dropped.load(std::memory_order_relaxed);
}

int Discovery::NextPending() {
  const int n = static_cast<int>(slots_.size());
  for (int i = 1; i <= n; ++i) {
    const int k = (last_served_ + i) % n;
    if (slots_[k]->state.load(std::memory_order_acquire) == kPending) return k;
  }
  return -1;
}

void Discovery::Run() {
  // Every pending slot, one search at a time, until none is left or Stop.
  for (int k; !worker_.stopping() && (k = NextPending()) >= 0;) {
    Slot& s = *slots_[k];
    s.state.store(kRunning, std::memory_order_relaxed);
    const int64_t t0 = MonotonicNowNs();
    detector_->Detect(s.image, s.rig ? &s.rig->camera(k) : nullptr, &s.found);
    search_ms_.Add((MonotonicNowNs() - t0) * 1e-6);
    searches_.fetch_add(1, std::memory_order_relaxed);
    last_served_ = k;
    s.state.store(kDone, std::memory_order_release);
  }
}

}  // namespace mct::daemon

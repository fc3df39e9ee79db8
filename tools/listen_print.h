// The decode + print path of `mctrack listen`, apart from the LCM socket so that tests and the
// fuzzer (tests/fuzz/listen_fuzz.cc) can feed it raw message bytes. Messages come from the
// network: malformed ones are counted and skipped (never thrown), and every string in them is
// printed through PrintableText (no terminal escape sequence, no invalid UTF-8 in JSON).
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdio>
#include <deque>
#include <map>
#include <optional>
#include <string>

#include "mctrack/object_pose_t.hpp"
#include "mctrack/tracker_status_t.hpp"

namespace mct::tools {

// Decode one LCM payload; false for anything malformed (bad hash, truncated, negative or
// oversized array or string lengths), checked before the generated decoder allocates.
bool DecodePose(const void* data, size_t size, mctrack::object_pose_t* out);
bool DecodeStatus(const void* data, size_t size, mctrack::tracker_status_t* out);

// A channel name as an LCM subscription regex that matches only itself.
std::string RegexEscape(const std::string& s);

extern const char* const kListenCsvHeader;
std::string ListenCsvRow(const mctrack::object_pose_t& m);

struct ListenPrintOptions {
  bool json = false;        // JSON lines instead of text blocks
  bool tty = false;         // redraw the block in place (10 Hz)
  double interval_s = 1.0;  // seconds between blocks when not a tty
  long count = 0;           // stop taking poses after this many (0 = no limit)
};

class Listener {
 public:
  using Clock = std::chrono::steady_clock;
  Listener(const ListenPrintOptions& o, FILE* out, FILE* csv) : o_(o), out_(out), csv_(csv) {}

  void OnPoseBytes(const void* data, size_t size);
  void OnStatusBytes(const void* data, size_t size);
  void OnPose(const mctrack::object_pose_t& m);
  void OnStatus(const mctrack::tracker_status_t& m);
  void MaybeDraw(bool final_block);
  void PrintSummary(double elapsed_s) const;
  long total() const { return total_; }
  long malformed() const { return malformed_; }

 private:
  struct ObjectStats {
    mctrack::object_pose_t last;
    long messages = 0;
    long state_counts[4] = {0, 0, 0, 0};  // SEARCHING, TRACKING, LOST, other
    long seq_gaps = 0;                    // frame sets missing between consecutive messages
    long seq_backwards = 0;               // repeated or out-of-order seq
    Clock::time_point first, latest;
    std::deque<Clock::time_point> window;  // receive times of the last 2 s (rate)
    bool fresh = false;                    // received since the last printed block
    double RateHz() const;
  };
  static double MeanRate(const ObjectStats& s);
  static std::string PoseLine(const ObjectStats& s);
  std::string StatusLine() const;
  void PrintPoseJson(const ObjectStats& s) const;
  void PrintStatusJson() const;
  void Malformed(const char* type);

  ListenPrintOptions o_;
  FILE* out_;
  FILE* csv_;
  std::map<std::string, ObjectStats> objects_;  // by object id as received
  std::optional<mctrack::tracker_status_t> status_;
  bool status_fresh_ = false;
  long total_ = 0, status_messages_ = 0, malformed_ = 0, ignored_objects_ = 0;
  Clock::time_point last_draw_ = Clock::now();
  int drawn_lines_ = 0;
};

}  // namespace mct::tools

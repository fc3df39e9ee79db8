// Fuzzes `mctrack listen`'s message path (tools/listen_print.h): byte 0 picks the message type
// (bit 0: pose / status) and the output (bit 1: JSON, bit 2: terminal redraw); the rest is the
// LCM payload as received. Output goes to /dev/null; one Listener lives across inputs, as in a
// long listen, so its per-object table and counters are exercised too.
#include <cstdio>

#include "tests/fuzz/fuzz_util.h"
#include "tools/listen_print.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static FILE* devnull = std::fopen("/dev/null", "w");
  static mct::tools::Listener* listeners[4] = {};
  if (size < 1) return 0;
  const int mode = (data[0] >> 1) & 3;
  if (listeners[mode] == nullptr) {
    mct::tools::ListenPrintOptions o;
    o.json = mode & 1;
    o.tty = mode & 2;
    listeners[mode] = new mct::tools::Listener(o, devnull, devnull);
  }
  mct::tools::Listener& l = *listeners[mode];
  if (data[0] & 1)
    l.OnStatusBytes(data + 1, size - 1);
  else
    l.OnPoseBytes(data + 1, size - 1);
  l.MaybeDraw(true);
  if (data[0] & 8) l.PrintSummary(1.0);
  return 0;
}

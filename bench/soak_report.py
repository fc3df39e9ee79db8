#!/usr/bin/env python3
"""Report of one bench/soak.sh run: RSS over time (growth after the warm-up), frame sets
published vs expected per object (the trigger sequence from the first to the last pose), the
sets lost inside / outside the stopped camera's gaps, reloads, and the daemon's stop summary.

Losses during the warm-up (start-up) are reported apart. A gap is the GAP_S seconds after each
scheduled stop (trigger n + j * n): the camera is silent
until the daemon re-arms it (250 ms stall timeout + 2 s re-arm delay) and the other cameras'
sets may then go out without it; GAP_S is generous on purpose. Trigger ticks the sim's trigger
thread skipped (it woke more than a period late: host overload) are no frame sets at all and
are reported apart. Exit 0 when every target holds, 1 otherwise.
"""
import argparse
import csv
import json
import os
import re
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests", "lcm"))
import latency_stats  # noqa: E402  (read_poses, losses, parse_log)

GAP_S = 5.0
RSS_LIMIT_KB = 1024


def rss_summary(path, warmup_s):
    rows = [{k: int(v) for k, v in r.items()} for r in csv.DictReader(open(path))]
    after = [r for r in rows if r["elapsed_s"] >= warmup_s]
    if len(after) < 2:
        return {"samples": len(rows), "error": "fewer than 2 samples after the warm-up"}
    t = [r["elapsed_s"] for r in after]
    y = [r["rss_kb"] for r in after]
    n = len(t)
    mt, my = sum(t) / n, sum(y) / n
    var = sum((a - mt) ** 2 for a in t)
    slope = sum((a - mt) * (b - my) for a, b in zip(t, y)) / var if var else 0.0
    return {"samples": len(rows), "rss_kb_start": rows[0]["rss_kb"], "rss_kb_warm": y[0],
            "rss_kb_end": y[-1], "rss_kb_max": max(y), "growth_kb": y[-1] - y[0],
            "slope_kb_per_h": slope * 3600.0, "threads_end": after[-1]["threads"],
            "threads_max": max(r["threads"] for r in after), "fds_end": after[-1]["fds"],
            "fds_max": max(r["fds"] for r in after)}


def set_losses(rows, stop_frames, gap_frames, warmup_frames):
    """Per object, over the trigger sequence from the first pose to the last: sets lost during
    the warm-up (start-up), inside the gaps, and outside them after the warm-up (the target)."""
    by_obj = {}
    for r in rows:
        by_obj.setdefault(r["object"], set()).add(r["seq"])
    out = {}
    for obj, seqs in sorted(by_obj.items()):
        first, last = min(seqs), max(seqs)
        lost = [s for s in range(first, last + 1) if s not in seqs]
        warm = [s for s in lost if s < warmup_frames]
        in_gap = [s for s in lost if s >= warmup_frames and s >= stop_frames and
                  (s - stop_frames) % stop_frames < gap_frames]
        outside = [s for s in lost if s >= warmup_frames and s not in in_gap]
        out[obj] = {"first_seq": first, "last_seq": last, "expected": last - first + 1,
                    "published": len(seqs), "lost": len(lost), "lost_in_warmup": len(warm),
                    "lost_in_gaps": len(in_gap), "lost_outside_gaps": len(outside),
                    "lost_outside_first": outside[:20]}
    return out


def log_summary(path):
    text = open(path, errors="replace").read()
    stop = latency_stats.parse_log(path)
    return {"reloads_ok": len(re.findall(r"in use from the next frame set", text)),
            "reloads_rejected": len(re.findall(r"reload rejected", text)),
            "rearms": len(re.findall(r"re-arming", text)),
            "lsan_reports": len(re.findall(r"ERROR: LeakSanitizer", text)),
            "asan_reports": len(re.findall(r"ERROR: AddressSanitizer", text)),
            "stop": stop}


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--csv", required=True)
    p.add_argument("--poses", required=True)
    p.add_argument("--log", required=True)
    p.add_argument("--fps", type=float, required=True)
    p.add_argument("--warmup", type=float, required=True)
    p.add_argument("--stop-frames", type=int, required=True)
    p.add_argument("--hup-every", type=float, required=True)
    p.add_argument("--daemon-rc", type=int, required=True)
    p.add_argument("--json")
    a = p.parse_args()
    rows = latency_stats.read_poses(a.poses) if os.path.isfile(a.poses) else []
    period_ns = 1e9 / a.fps
    seq_missing, ticks_skipped, _ = latency_stats.losses(rows, period_ns) if rows else (0, 0, 0)
    j = {"rss": rss_summary(a.csv, a.warmup),
         "sets": set_losses(rows, a.stop_frames, int(GAP_S * a.fps), int(a.warmup * a.fps)),
         "seq_missing": seq_missing, "trigger_ticks_skipped": ticks_skipped,
         "log": log_summary(a.log), "daemon_rc": a.daemon_rc, "gap_s": GAP_S}
    r, lg = j["rss"], j["log"]
    print("RSS: %s" % (r.get("error") or
                       "%d kB at start, %d kB after the warm-up, %d kB at the end (max %d): growth "
                       "%+d kB (limit %d), trend %+.0f kB/h; threads %d (max %d), fds %d (max %d)"
                       % (r["rss_kb_start"], r["rss_kb_warm"], r["rss_kb_end"], r["rss_kb_max"],
                          r["growth_kb"], RSS_LIMIT_KB, r["slope_kb_per_h"], r["threads_end"],
                          r["threads_max"], r["fds_end"], r["fds_max"])))
    for obj, s in j["sets"].items():
        print("frame sets (%s): %d published of %d expected (seq %d..%d); lost %d: %d in the "
              "warm-up, %d inside the stopped camera's gaps, %d outside%s" %
              (obj, s["published"], s["expected"], s["first_seq"], s["last_seq"], s["lost"],
               s["lost_in_warmup"], s["lost_in_gaps"], s["lost_outside_gaps"],
               (" (first: %s)" % s["lost_outside_first"]) if s["lost_outside_first"] else ""))
    print("trigger ticks skipped by the sim's trigger thread (host overload, no frame set made): %d"
          % ticks_skipped)
    st = lg["stop"] or {}
    print("reloads: %d accepted, %d rejected; camera re-arms: %d; daemon exit %d; LeakSanitizer "
          "reports %d, AddressSanitizer reports %d" %
          (lg["reloads_ok"], lg["reloads_rejected"], lg["rearms"], a.daemon_rc, lg["lsan_reports"],
           lg["asan_reports"]))
    if st:
        print("daemon stop summary: %.1f s, %d frame sets (%d incomplete, %d late frames), %d drops"
              % (st["run_s"], st["sets"], st["incomplete"], st["late_frames"], st["drops"]))
    failures = []
    if "error" in r or r["growth_kb"] >= RSS_LIMIT_KB:
        failures.append("RSS growth after the warm-up")
    if not j["sets"]:
        failures.append("no pose received")
    if any(s["lost_outside_gaps"] for s in j["sets"].values()):
        failures.append("frame sets lost outside the gaps")
    if a.daemon_rc != 0 or lg["lsan_reports"] or lg["asan_reports"]:
        failures.append("daemon exit / sanitizer report")
    if lg["reloads_rejected"]:
        failures.append("a reload was rejected")
    j["failures"] = failures
    if a.json:
        json.dump(j, open(a.json, "w"), indent=1)
    print("PASS" if not failures else "FAIL: " + "; ".join(failures))
    return 0 if not failures else 1


if __name__ == "__main__":
    sys.exit(main())

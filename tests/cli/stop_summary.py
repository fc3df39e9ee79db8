#!/usr/bin/env python3
"""Checks mctrackd's per-camera stop-summary lines (stderr log) against a Python expression.

usage: stop_summary.py LOG CAMERAS EXPR
Per camera line: frames, inline (detections that searched the full frame), background (full
frames run in the background), skipped (background requests skipped while busy), late (frames
searched with a late prediction), old (searched in full: the prediction too far from the frame), refined (predicted markers refined in place), regions
(predicted markers found by a region search). EXPR is evaluated per camera with those names; exit 1 with the
camera's figures if it is false for one, or if the log has not CAMERAS summary lines.
"""
import re
import sys

PATTERN = re.compile(
    r"(cam\w*): (?P<frames>\d+) frames,.*; (?P<inline>\d+) of \d+ detections searched the full "
    r"frame; (?P<background>\d+) background full frames \((?P<skipped>\d+) skipped.*; "
    r"(?P<late>\d+) frames searched with a late prediction, (?P<old>\d+) in full \(the "
    r"prediction more than 6 periods away\); (?P<refined>\d+) tracked markers "
    r"refined in place, (?P<regions>\d+) found in regions")


def main():
    log, cameras, expr = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    seen = 0
    ok = True
    for line in open(log, errors="replace"):
        m = PATTERN.search(line)
        if not m:
            continue
        seen += 1
        v = {k: int(x) for k, x in m.groupdict().items()}
        good = eval(expr, {}, dict(v))  # test-only expressions written in our scripts
        print(f"{m.group(1)}: {v} -> {'ok' if good else 'FAILS ' + expr}")
        ok = ok and good
    if seen != cameras:
        print(f"{seen} camera summary lines, want {cameras}")
        return 1
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""Checks aravis.e2e's camera kill and restart from what a subscriber saw on LCM (no log lines):
poses (pose_recorder.py CSV: utime = exposure time, Unix us) and status (its --status-csv rows).

- while the camera is gone (from KILLED + 1 s to RESTARTED), poses keep coming at >= --min-rate of
  the configured rate, from the other cameras;
- from the kill on, no gap between consecutive frame sets' poses exceeds --max-gap-s: nothing
  waits for the gone camera's calls (each blocks up to 2.5 s in Aravis);
- the lost camera's status reaches ERROR (state 1) before it is restarted;
- it rejoins: the first pose fused from all cameras again comes <= --max-rejoin-s after RESTARTED.
Usage: check_kill.py POSES STATUS --camera cam1 --cameras N --fps F --killed T --restarted T
Exit 0 when all hold (prints the figures), 1 when one fails.
"""
import argparse
import csv
import sys


def main():
    p = argparse.ArgumentParser()
    p.add_argument("poses")
    p.add_argument("status")
    p.add_argument("--camera", required=True)
    p.add_argument("--cameras", type=int, required=True)
    p.add_argument("--fps", type=float, required=True)
    p.add_argument("--killed", type=float, required=True, help="kill time, Unix s")
    p.add_argument("--restarted", type=float, required=True, help="restart time, Unix s")
    p.add_argument("--min-rate", type=float, default=0.9)
    p.add_argument("--max-rejoin-s", type=float, default=2.0)
    p.add_argument("--max-gap-s", type=float, default=0.5)
    a = p.parse_args()
    with open(a.poses, newline="") as f:
        poses = [(int(r["utime"]) * 1e-6, int(r["num_cameras"])) for r in csv.DictReader(f)]
    with open(a.status, newline="") as f:
        status = [r for r in csv.DictReader(f) if r["camera_id"] == a.camera]
    bad = []
    t0, t1 = a.killed + 1.0, a.restarted
    during = [n for t, n in poses if t0 <= t < t1]
    rate = len(during) / (t1 - t0) / a.fps
    print("while %s was gone: %d poses in %.2f s = %.0f %% of %g Hz, from %s cameras" % (
        a.camera, len(during), t1 - t0, 100 * rate, a.fps, sorted(set(during))))
    if rate < a.min_rate:
        bad.append("poses came at %.0f %% of the rate while %s was gone (need %.0f %%)" %
                   (100 * rate, a.camera, 100 * a.min_rate))
    if any(n >= a.cameras for n in during):
        bad.append("a pose fused %d cameras while %s was gone" % (a.cameras, a.camera))
    times = sorted(set(t for t, _ in poses if t >= a.killed))
    gaps = [(b - a_, a_) for a_, b in zip(times, times[1:])]
    if gaps:
        gap, at = max(gaps)
        print("largest gap between poses from the kill on: %.0f ms (%.2f s after the kill)" % (
            1e3 * gap, at - a.killed))
        if gap > a.max_gap_s:
            bad.append("poses stopped for %.2f s (%.2f s after the kill; limit %.2f s)" % (
                gap, at - a.killed, a.max_gap_s))
    else:
        bad.append("no pose after the kill")
    errors = [float(r["recv_realtime_s"]) for r in status
              if r["state"] == "1" and a.killed <= float(r["recv_realtime_s"]) <= a.restarted + 1]
    if errors:
        print("%s status ERROR %.2f s after the kill" % (a.camera, errors[0] - a.killed))
    else:
        bad.append("no status message showed %s in ERROR after the kill" % a.camera)
    back = [t for t, n in poses if t >= a.restarted and n >= a.cameras]
    if back:
        print("%s rejoined: first %d-camera pose %.2f s after the restart" % (
            a.camera, a.cameras, back[0] - a.restarted))
        if back[0] - a.restarted > a.max_rejoin_s:
            bad.append("%s rejoined %.2f s after its restart (limit %.1f s)" % (
                a.camera, back[0] - a.restarted, a.max_rejoin_s))
    else:
        bad.append("%s never rejoined: no %d-camera pose after the restart" % (a.camera, a.cameras))
    for b in bad:
        print("FAIL: " + b, file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

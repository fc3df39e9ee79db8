#!/usr/bin/env python3
"""Test tool (issue 13): a detection-node stand-in that replays recorded detections
(detections.jsonl, docs/formats.md format B, e.g. from `mctrack simulate`) as node_detections_t
at a fixed rate, for some of the file's cameras, with the PyPI lcm package and the generated
Python types. Triggers lie on an absolute CLOCK_REALTIME grid (tick = t / period), and the frame
replayed at tick n is n mod K (K = frames in the file), so several replay processes (several
"nodes") agree on trigger times and scene frames without talking to each other, as triggered
cameras on PTP-synchronised hosts do. frame_seq = the tick: a fusion node's frame_set_seq mod K
is the scene frame (tests/lcm/compare_trajectory.py --period-frames K).

--clock-offset-ms / --jitter-ms: every realtime stamp sent is that far off (jitter: uniform in
[-J, +J], seeded), as from a host whose clock is not synchronised; not told to the receiver.

Usage: replay_detections.py --types DIR --detections FILE --cameras cam0,cam1 --node-id ID
       --calibration-id ID [--url URL] [--fps F] [--duration S] [--clock-offset-ms O]
       [--jitter-ms J] [--seed N] [--prefix MCTRACK_NODE_DETECTIONS_]
Prints the messages sent; exit 0, 2 on bad input.
"""
import argparse
import json
import random
import sys
import time


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--types", required=True)
    p.add_argument("--detections", required=True)
    p.add_argument("--cameras", required=True)
    p.add_argument("--node-id", required=True)
    p.add_argument("--calibration-id", required=True)
    p.add_argument("--url", default="udpm://239.255.76.67:7667?ttl=0")
    p.add_argument("--prefix", default="MCTRACK_NODE_DETECTIONS_")
    p.add_argument("--fps", type=float, default=30.0)
    p.add_argument("--duration", type=float, default=5.0)
    p.add_argument("--clock-offset-ms", type=float, default=0.0)
    p.add_argument("--jitter-ms", type=float, default=0.0)
    p.add_argument("--seed", type=int, default=1)
    a = p.parse_args()
    sys.path.insert(0, a.types)
    import lcm
    from mctrack import node_detections_t
    lines = open(a.detections).read().splitlines()
    frames = [json.loads(l) for l in lines[1:] if l.strip()]
    cams = a.cameras.split(",")
    if not frames or any(c not in frames[0]["cameras"] and
                         all(c not in f["cameras"] for f in frames) for c in cams):
        print("replay_detections: error: no frames, or a camera not in %s" % a.detections,
              file=sys.stderr)
        return 2
    rng = random.Random(a.seed)
    lc = lcm.LCM(a.url)
    period = int(round(1e9 / a.fps))
    off = int(a.clock_offset_ms * 1e6)
    now = time.clock_gettime_ns(time.CLOCK_REALTIME)
    tick = now // period + 2
    end = now + int(a.duration * 1e9)
    sent = 0
    while tick * period < end:
        t = tick * period
        delay = (t - time.clock_gettime_ns(time.CLOCK_REALTIME)) * 1e-9
        if delay > 0:
            time.sleep(delay)
        frame = frames[tick % len(frames)]
        mono_minus_rt = time.clock_gettime_ns(time.CLOCK_MONOTONIC) - \
            time.clock_gettime_ns(time.CLOCK_REALTIME)
        for c in cams:
            dets = frame["cameras"].get(c, [])
            m = node_detections_t()
            jit = int(rng.uniform(-a.jitter_ms, a.jitter_ms) * 1e6) if a.jitter_ms > 0 else 0
            err = off + jit  # this message's clock error, on every realtime stamp
            stamp = t + err
            m.node_id, m.calibration_id, m.camera_id = a.node_id, a.calibration_id, c
            m.frame_seq, m.source_frame = tick, tick % len(frames)
            m.trigger_realtime_ns = m.exposure_realtime_ns = stamp
            m.utime = stamp // 1000
            m.arrival_realtime_ns = stamp + 1000000
            m.detect_done_realtime_ns = time.clock_gettime_ns(time.CLOCK_REALTIME) + err
            m.exposure_mono_ns = t + mono_minus_rt
            m.arrival_mono_ns = m.exposure_mono_ns + 1000000
            m.detect_done_mono_ns = m.detect_done_realtime_ns - err + mono_minus_rt
            m.full_frame = False
            m.num_markers = len(dets)
            m.marker_ids = [d["id"] for d in dets]
            m.corners = [[v for xy in d["corners"] for v in xy] for d in dets]
            lc.publish(a.prefix + c, m.encode())
            sent += 1
        tick += 1
    print("replay_detections %s: %d messages sent (%s)" % (a.node_id, sent, a.cameras))
    return 0


if __name__ == "__main__":
    sys.exit(main())

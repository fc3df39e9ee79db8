#!/usr/bin/env python3
"""Where a detection node's time goes, from its node_detections_t stamps (bench/scaleout_cameras.sh;
all namespaces share one clock): exposure -> arrival on the node (camera delivery), arrival ->
detection done (the frame's wait in the pool plus its detection), detection done -> received
here (the node's publish queue, LCM's send, the network, this subscriber's wake-up), and the
share of full-frame searches; with --predictions-url also the fusion node's predictions for those
cameras: how many are empty (the node then searches the full frame) and how far their frame time
is from the moment they arrive here. Subscribes to the given cameras' channels only.

Usage: node_phases.py --types DIR --url URL --cameras cam0,cam1 --seconds S [--after S]
                     [--predictions-url URL]
  --after: seconds to skip first (start-up); prints one line per phase: p50 / p99 ms.
"""
import argparse
import math
import select
import sys
import time


def pct(v, q):
    v = sorted(v)
    return v[max(0, math.ceil(q * len(v)) - 1)] if v else float("nan")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--types", required=True)
    ap.add_argument("--url", required=True)
    ap.add_argument("--cameras", required=True)
    ap.add_argument("--seconds", type=float, required=True)
    ap.add_argument("--after", type=float, default=0.0)
    ap.add_argument("--prefix", default="MCTRACK_NODE_DETECTIONS_")
    ap.add_argument("--predictions-url")
    a = ap.parse_args()
    sys.path.insert(0, a.types)
    import lcm
    from mctrack import marker_predictions_t, node_detections_t
    lc = lcm.LCM(a.url)
    lcs = [lc]
    rows, preds = [], []
    t_start = time.time() + a.after

    def handle(_channel, data):
        now = time.time_ns()
        if now < t_start * 1e9:
            return
        m = node_detections_t.decode(data)
        rows.append((m.arrival_realtime_ns - m.exposure_realtime_ns,
                     m.detect_done_realtime_ns - m.arrival_realtime_ns,
                     now - m.detect_done_realtime_ns, m.full_frame))

    def handle_prediction(_channel, data):
        now = time.time_ns()
        if now < t_start * 1e9:
            return
        m = marker_predictions_t.decode(data)
        preds.append((m.num_markers, (m.for_trigger_realtime_ns - now) * 1e-6))

    for c in a.cameras.split(","):
        lc.subscribe(a.prefix + c, handle).set_queue_capacity(1000)
    if a.predictions_url:
        lcs.append(lcm.LCM(a.predictions_url))
        for c in a.cameras.split(","):
            lcs[1].subscribe("MCTRACK_PREDICTIONS_" + c, handle_prediction).set_queue_capacity(1000)
    t_end = t_start + a.seconds
    while time.time() < t_end:
        r, _, _ = select.select([x.fileno() for x in lcs], [], [], 0.05)
        for x in lcs:
            if x.fileno() in r:
                x.handle()
    if not rows:
        print("node phases: no message received")
        return 1
    names = ["exposure -> node arrival", "node arrival -> detection done",
             "detection done -> received by a subscriber in the fusion namespace"]
    for i, n in enumerate(names):
        v = [x[i] * 1e-6 for x in rows]
        print("  real node %s: p50 %.2f p99 %.2f ms" % (n, pct(v, .5), pct(v, .99)))
    print("  real node: %d messages in %.0f s, %.1f %% searched the full frame" % (
        len(rows), a.seconds, 100.0 * sum(1 for x in rows if x[3]) / len(rows)))
    if preds:
        late = [x[1] for x in preds]
        print("  fusion node's predictions for them: %d, %.1f %% empty; their frame time - arrival "
              "here p1 %.1f p50 %.1f p99 %.1f ms" % (
                  len(preds), 100.0 * sum(1 for x in preds if x[0] == 0) / len(preds),
                  pct(late, .01), pct(late, .5), pct(late, .99)))
    return 0


if __name__ == "__main__":
    sys.exit(main())

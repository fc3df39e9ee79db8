#!/usr/bin/env python3
"""Which stage makes a frame set late (bench/scaleout_cameras.sh; issue 13): every camera's
node_detections_t of the window is kept (raw, decoded after the window so that this SCHED_OTHER
probe does not fall behind), then joined with the fusion node's poses (the pose recorder's CSV,
frame_set_seq = the trigger's tick = every camera's frame_seq) by trigger. Only the senders'
stamps and the fusion node's are used (all namespaces share one clock), never this probe's own
reception time: per set the camera whose detection finished last (the set's critical camera),
its node's exposure -> arrival on the node, arrival -> detection done, then detection done ->
the set's last reception at the fusion node (the node's sender queue, LCM's send, the network,
the fusion node's receive threads), that -> publish (assembly, solve, publish), and which
cameras never delivered (a frame the node dropped or a datagram lost: the set waits until the
camera's next frame passes it, or the deadline). --trace DIR: mctrackd's per-message traces
(MCTRACKD_TEST_TRACE, daemon/trace.h) split the middle part: detection done -> sent on the node,
sent -> received by the fusion node's receiver, received -> popped by the tracker thread.

Usage: set_phases.py --types DIR --url URL --messages JSON --seconds S [--after S]   (the window)
       set_phases.py --report --messages JSON --poses CSV [--limit-ms 8] [--trace DIR] [--worst N]
Prints the phases' p50 / p99 over all sets, then the sets above --limit-ms, each with its
critical camera's phases or what it waited for.
"""
import argparse
import csv
import glob
import json
import math
import os
import select
import sys
import time


def pct(v, q):
    v = sorted(v)
    return v[max(0, math.ceil(q * len(v)) - 1)] if v else float("nan")


def read_traces(d):
    """mctrackd's MCTRACKD_TEST_TRACE rows: the nodes' "sent" and the fusion node's "received"
    keyed (camera, frame_seq), its "set" rows keyed frame_set_seq."""
    rows = {"sent": {}, "received": {}, "set": {}}
    for f in glob.glob(os.path.join(d, "*.csv")):
        with open(f) as fh:
            for r in csv.DictReader(fh):
                k = r.pop("kind")
                v = {c: int(x) for c, x in r.items() if c not in ("camera",)}
                v["camera"] = r["camera"]
                if k == "set":
                    rows[k][v["seq"]] = v
                elif k in rows:
                    rows[k][(r["camera"], v["seq"])] = v
    return rows


# The phases of a set's critical camera (the one received last), in order: (key, name, from, to)
# over the stamps of its node's "sent" row (n.), the fusion node's "received" row (r.) and "set"
# row (s.).
PHASES = [
    ("exp_arr", "exposure -> arrival on its node", "n.trigger_ns", "n.arrival_ns"),
    ("arr_pop", "arrival -> its detection thread takes it (pool wait)", "n.arrival_ns",
     "n.frame_popped_ns"),
    ("pop_start", "taken -> detection starts (slot, snapshot, predictions)", "n.frame_popped_ns",
     "n.detect_start_ns"),
    ("detect", "detection (start -> done)", "n.detect_start_ns", "n.detect_done_ns"),
    ("det_tx", "detection done -> the node's sender takes it", "n.detect_done_ns",
     "n.sender_popped_ns"),
    ("tx", "sender: encode + publish", "n.sender_popped_ns", "n.sent_ns"),
    ("net", "sent -> LCM receive thread at the fusion node", "n.sent_ns", "r.lcm_received_ns"),
    ("rx", "LCM receive thread -> receiver handles it", "r.lcm_received_ns", "r.handled_ns"),
    ("push", "handled -> pushed to the tracker queue", "r.handled_ns", "r.pushed_ns"),
    ("pop", "pushed -> the tracker thread takes it", "r.pushed_ns", "s.last_popped_ns"),
    ("emit", "taken -> the set is emitted", "s.last_popped_ns", "s.emitted_ns"),
    ("solve", "emitted -> solved", "s.emitted_ns", "s.solved_ns"),
    ("pub", "solved -> published", "s.solved_ns", "s.published_ns"),
]
REASONS = ["complete", "deadline", "evicted", "superseded", "flushed", "passed"]


def phases_from_trace(sent, rec, st):
    """The critical camera's phases (ms) of one set where the traces have them."""
    src = {"n": sent, "r": rec, "s": st}
    out = {}
    for key, _name, a, b in PHASES:
        x, y = src[a[0]], src[b[0]]
        if x is not None and y is not None and x.get(a[2:]) and y.get(b[2:]):
            out[key] = (y[b[2:]] - x[a[2:]]) * 1e-6
    return out


def record(a):
    """The window's node_detections_t, decoded after it (stamps on CLOCK_MONOTONIC)."""
    sys.path.insert(0, a.types)
    import lcm
    from mctrack import node_detections_t
    lc = lcm.LCM(a.url)
    raw = []
    lc.subscribe(a.prefix + ".*", lambda _c, d: raw.append(d)).set_queue_capacity(10000)
    t_start = time.time() + a.after
    t_end = t_start + a.seconds
    while time.time() < t_start:
        if select.select([lc.fileno()], [], [], 0.05)[0]:
            lc.handle()
    raw.clear()
    while time.time() < t_end:
        if select.select([lc.fileno()], [], [], 0.05)[0]:
            lc.handle()
    rt_minus_mono = time.clock_gettime_ns(time.CLOCK_REALTIME) - \
        time.clock_gettime_ns(time.CLOCK_MONOTONIC)
    by_tick, nodes = {}, {}
    for d in raw:
        m = node_detections_t.decode(d)
        nodes[m.camera_id] = m.node_id
        by_tick.setdefault(m.frame_seq, {})[m.camera_id] = (
            m.exposure_realtime_ns - rt_minus_mono, m.arrival_realtime_ns - rt_minus_mono,
            m.detect_done_realtime_ns - rt_minus_mono)
    with open(a.messages, "w") as fh:
        json.dump({"by_tick": by_tick, "nodes": nodes}, fh)
    return 0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--types", required=True)
    ap.add_argument("--url")
    ap.add_argument("--poses")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--after", type=float, default=0.0)
    ap.add_argument("--limit-ms", type=float, default=8.0)
    ap.add_argument("--prefix", default="MCTRACK_NODE_DETECTIONS_")
    ap.add_argument("--trace")
    ap.add_argument("--worst", type=int, default=12)
    ap.add_argument("--period-frames", type=int, default=0,
                    help="K: the scene repeats every K frames (its wrap, frame K-1 -> 0, is a "
                    "jump of the object); the sets at the wrap are shown apart")
    ap.add_argument("--messages", required=True,
                    help="record: the window's messages go here (JSON); report: read from here")
    ap.add_argument("--report", action="store_true",
                    help="after the run (the nodes stopped and wrote their traces): the report")
    a = ap.parse_args()
    if not a.report:
        return record(a)
    sys.path.insert(0, a.types)
    with open(a.messages) as fh:
        j = json.load(fh)
    by_tick = {int(k): v for k, v in j["by_tick"].items()}
    nodes = j["nodes"]
    if not by_tick:
        print("set phases: no message received")
        return 1
    ticks = sorted(by_tick)
    lo, hi = ticks[0] + 1, ticks[-1] - 1  # whole sets only
    cams = sorted(nodes, key=lambda c: int(c[3:]) if c[3:].isdigit() else c)
    poses = {}
    for _ in range(50):  # the recorder (SCHED_OTHER) writes a row per pose, flushed: it may lag
        with open(a.poses) as fh:
            poses = {int(r["frame_set_seq"]): r for r in csv.DictReader(fh)}
        if poses and max(poses) >= hi:
            break
        time.sleep(0.1)
    poses = {s: r for s, r in poses.items() if lo <= s <= hi}
    tr = read_traces(a.trace) if a.trace else {"sent": {}, "received": {}, "set": {}}
    rows = []
    for s in sorted(poses):
        p = poses[s]
        got = by_tick.get(s, {})
        exp = int(p["exposure_mono_ns"])
        last_rx, pub = int(p["detection_done_mono_ns"]), int(p["publish_mono_ns"])
        missing = [c for c in cams if c not in got]
        st = tr["set"].get(s)
        # The critical camera: the fusion node's (received last) where traced, else the one whose
        # detection finished last by the nodes' stamps.
        crit = st["camera"] if st and st["camera"] != "-" else (
            max(got, key=lambda c: got[c][2]) if got else None)
        e, ar, dd = got.get(crit, (exp, exp, exp))
        row = {"seq": s, "total": (pub - exp) * 1e-6, "missing": missing, "crit": crit,
               "node": nodes.get(crit, "?"), "exp_arr": (ar - e) * 1e-6,
               "arr_det": (dd - ar) * 1e-6, "det_rx": (last_rx - dd) * 1e-6,
               "rx_pub": (pub - last_rx) * 1e-6,
               "reason": REASONS[st["reason"]] if st else "?"}
        row.update(phases_from_trace(tr["sent"].get((crit, s)), tr["received"].get((crit, s)), st))
        rows.append(row)
    print("  set phases over %d sets (ticks %d-%d), %d cameras; the critical camera = the one "
          "whose detection finished last:" % (len(rows), lo, hi, len(cams)))
    names = [("total", "exposure -> publish"),
             ("exp_arr", "critical camera: exposure -> arrival on its node"),
             ("arr_det", "critical camera: arrival -> detection done"),
             ("det_rx", "critical camera's detection done -> the set's last reception"),
             ("rx_pub", "last reception -> publish")]
    names += [(k, "  traced: " + n) for k, n, _a, _b in PHASES]
    for key, name in names:
        v = [r[key] for r in rows if key in r]
        if v:
            print("    %s: p50 %.2f p99 %.2f max %.2f ms" % (name, pct(v, .5), pct(v, .99), max(v)))
    if a.period_frames > 0:
        k = a.period_frames
        parts = [("scene frame 0 (the wrap: the object jumps)", lambda q: q % k == 0),
                 ("scene frame 1 (the frame after it)", lambda q: q % k == 1),
                 ("every other set", lambda q: q % k not in (0, 1))]
        for name, sel in parts:
            v = [r["total"] for r in rows if sel(r["seq"])]
            if v:
                print("    exposure -> publish, %s: %d sets, p50 %.2f p99 %.2f max %.2f ms" % (
                    name, len(v), pct(v, .5), pct(v, .99), max(v)))
    crit_nodes = {}
    for r in rows:
        crit_nodes[r["node"]] = crit_nodes.get(r["node"], 0) + 1
    print("    critical camera's node: %s" % ", ".join(
        "%s %d" % kv for kv in sorted(crit_nodes.items())))
    late = [r for r in rows if r["total"] > a.limit_ms]
    print("  %d of %d sets above %.1f ms (%.2f %%):" % (len(late), len(rows), a.limit_ms,
                                                      100.0 * len(late) / max(1, len(rows))))
    for r in sorted(late, key=lambda r: -r["total"])[:a.worst]:
        traced = " ".join("%s %.2f" % (k, r[k]) for k, _n, _a, _b in PHASES if k in r)
        print("    set %d (scene frame %s): %.2f ms (%s); missing %s; critical %s (%s): %s" % (
            r["seq"], r["seq"] % a.period_frames if a.period_frames else "?", r["total"], r["reason"], ",".join(r["missing"]) or "none", r["crit"],
            r["node"], traced or "exp->arr %.2f arr->det %.2f det->last rx %.2f rx->pub %.2f" % (
                r["exp_arr"], r["arr_det"], r["det_rx"], r["rx_pub"])))
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""Records every mctrack.object_pose_t published on the MCTRACK_POSE_* channels to a CSV, with
the same columns and number formatting as `mctrack listen --csv` (an independent second receiver:
PyPI lcm package + the lcm-gen generated Python types, no mctrack code).

Usage: pose_recorder.py --types DIR --csv OUT.csv [--url URL] [--count N] [--timeout S]
                        [--channel REGEX] [--ready FILE] [--status-csv FILE]
--status-csv also records each camera of every tracker_status_t (channel MCTRACK_STATUS, 1 Hz):
one row per camera, with its receive time in seconds on CLOCK_REALTIME (comparable with the
event times the tests take with `date +%s.%N`).
--health-csv also records each camera of every camera_health_t (channel MCTRACK_CAMERA_HEALTH,
bumped-camera detection): one row per camera with the receive time as above and the message.
Stops after --count poses (0 = no limit) or --timeout seconds, or on SIGINT/SIGTERM. The CSV is
flushed after each row. Exit 0 when at least one pose was recorded, 1 when none was (or on a bad
url), 2 on usage errors.
"""
import argparse
import os
import signal
import sys
import time

CSV_HEADER = ("frame_set_seq,object,state,utime,x_m,y_m,z_m,qw,qx,qy,qz,rms_px,num_cameras,"
              "num_markers,exposure_mono_ns,arrival_mono_ns,detection_done_mono_ns,"
              "solve_done_mono_ns,publish_mono_ns")
STATE_NAMES = {0: "SEARCHING", 1: "TRACKING", 2: "LOST"}


def csv_row(m):
    """One CSV line: %.17g round-trips a double, %.9g the float rms (as `mctrack listen`)."""
    d = lambda x: "%.17g" % x  # noqa: E731
    fields = [str(m.frame_set_seq), m.object_id, STATE_NAMES.get(m.state, "UNKNOWN"),
              str(m.utime)]
    fields += [d(v) for v in m.rig_from_object_position]
    fields += [d(v) for v in m.rig_from_object_quaternion]
    fields += ["%.9g" % m.rms_reprojection_px, str(m.num_cameras), str(m.num_markers)]
    fields += [str(m.exposure_mono_ns), str(m.arrival_mono_ns), str(m.detection_done_mono_ns),
               str(m.solve_done_mono_ns), str(m.publish_mono_ns)]
    return ",".join(fields)


def parse_args():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    default_types = os.path.join(os.environ.get("MCT_BUILD_DIR", ""), "lcmtypes", "python")
    p.add_argument("--types", default=default_types,
                   help="folder of the generated Python package mctrack (default "
                        "$MCT_BUILD_DIR/lcmtypes/python)")
    p.add_argument("--url", default="udpm://239.255.76.67:7667?ttl=0", help="LCM url")
    p.add_argument("--csv", required=True, help="output CSV")
    p.add_argument("--count", type=int, default=0, help="stop after N poses (0: no limit)")
    p.add_argument("--timeout", type=float, default=10.0, help="stop after S seconds")
    p.add_argument("--channel", default="MCTRACK_POSE_.*", help="channel regex")
    p.add_argument("--ready", help="write this file once subscribed")
    p.add_argument("--status-csv", help="also record MCTRACK_STATUS, a row per camera")
    p.add_argument("--health-csv", help="also record MCTRACK_CAMERA_HEALTH, a row per camera")
    a = p.parse_args()
    if a.count < 0 or not a.timeout > 0:
        p.error("--count must be >= 0 and --timeout > 0")
    if not os.path.isfile(os.path.join(a.types, "mctrack", "__init__.py")):
        p.error("--types %r does not hold the generated package mctrack" % a.types)
    return a


def main():
    a = parse_args()
    sys.path.insert(0, a.types)
    import lcm  # PyPI package
    from mctrack import object_pose_t

    try:
        lc = lcm.LCM(a.url)
    except (RuntimeError, OSError) as e:
        print("pose_recorder: error: cannot open LCM url %r: %s" % (a.url, e), file=sys.stderr)
        return 1
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    counts = {}
    out = open(a.csv, "w")
    out.write(CSV_HEADER + "\n")
    out.flush()

    def on_pose(channel, data):
        if a.count and sum(counts.values()) >= a.count:
            return
        m = object_pose_t.decode(data)
        out.write(csv_row(m) + "\n")
        out.flush()
        counts[m.object_id] = counts.get(m.object_id, 0) + 1

    # LCM queues at most 30 messages per subscription for handle() and drops the newest beyond:
    # a Python subscriber at nice 19 on a loaded machine falls that far behind (seq gaps).
    lc.subscribe(a.channel, on_pose).set_queue_capacity(1000)
    if a.status_csv:
        from mctrack import tracker_status_t
        status_out = open(a.status_csv, "w")
        status_out.write("recv_realtime_s,calibration_id,camera_id,state,fps,frames,drops\n")
        status_out.flush()

        def on_status(channel, data):
            m = tracker_status_t.decode(data)
            now = time.time()
            for c in m.cameras:
                status_out.write("%.6f,%s,%s,%d,%.3f,%d,%d\n" % (
                    now, m.calibration_id, c.camera_id, c.state, c.fps, c.frames, c.drops))
            status_out.flush()

        lc.subscribe("MCTRACK_STATUS", on_status)
    if a.health_csv:
        from mctrack import camera_health_t
        health_out = open(a.health_csv, "w")
        health_out.write("recv_realtime_s,utime,camera_id,state,baseline_px,current_px,cusum,"
                         "suspect_since_utime,alarms,message\n")
        health_out.flush()

        def on_health(channel, data):
            m = camera_health_t.decode(data)
            now = time.time()
            for c in range(m.num_cameras):
                health_out.write("%.6f,%d,%s,%d,%.4f,%.4f,%.3f,%d,%d,\"%s\"\n" % (
                    now, m.utime, m.camera_ids[c], m.state[c], m.baseline_px[c],
                    m.current_px[c], m.cusum[c], m.suspect_since_utime[c], m.alarms[c],
                    m.message.replace('"', "'")))
            health_out.flush()

        lc.subscribe("MCTRACK_CAMERA_HEALTH", on_health)
    if a.ready:
        with open(a.ready, "w") as f:
            f.write("ready\n")
    deadline = time.monotonic() + a.timeout
    errors = 0
    while not stop and (not a.count or sum(counts.values()) < a.count):
        left = deadline - time.monotonic()
        if left <= 0:
            break
        try:
            lc.handle_timeout(max(1, min(100, int(left * 1000))))
        except (InterruptedError, OSError):
            # The lcm package raises OSError when a signal interrupts its select(); the loop
            # condition sees the stop flag once the Python handler has run.
            errors += 1
            if errors > 100:
                raise
    out.close()
    total = sum(counts.values())
    print("pose_recorder: %d poses %s -> %s" % (total, counts, a.csv))
    if total == 0:
        print("pose_recorder: error: no pose on %s (url %s) within %.1f s"
              % (a.channel, a.url, a.timeout), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""Records node_clock_t messages (tests/cli/daemon_scaleout_ptp.sh): one JSON line per message
with this node's figures and its peers'. Stops after --timeout s or on SIGINT."""
import argparse
import json
import select
import signal
import sys
import time


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--types", required=True, help="generated python types directory")
    ap.add_argument("--url", default="udpm://239.255.76.67:7667?ttl=0")
    ap.add_argument("--channel", default="MCTRACK_NODE_CLOCK")
    ap.add_argument("--out", required=True)
    ap.add_argument("--timeout", type=float, default=60)
    a = ap.parse_args()
    sys.path.insert(0, a.types)
    import lcm
    from mctrack import node_clock_t

    out = open(a.out, "w")
    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))

    def on(channel, data):
        m = node_clock_t.decode(data)
        # lcm-gen's python decodes boolean arrays as map objects.
        valid, beyond = list(m.peer_valid), list(m.peer_beyond_tolerance)
        peers = [dict(id=m.peer_ids[i], valid=valid[i],
                      offset_ns=m.peer_offset_from_master_ns[i], port_state=m.peer_port_state[i],
                      beyond=beyond[i], estimate_ms=m.peer_estimate_ms[i])
                 for i in range(m.num_peers)]
        out.write(json.dumps(dict(node=m.node_id, role=m.role, source=m.source, valid=m.valid,
                                  error=m.error, offset_ns=m.offset_from_master_ns,
                                  path_delay_ns=m.mean_path_delay_ns, port_state=m.port_state,
                                  gm_present=m.gm_present, gm_identity=m.gm_identity,
                                  reading_age_ms=m.reading_age_ms, sync_age_ms=m.sync_age_ms,
                                  peers=peers)) + "\n")
        out.flush()

    lc = lcm.LCM(a.url)
    lc.subscribe(a.channel, on)
    end = time.time() + a.timeout
    while not stop and time.time() < end:
        r, _, _ = select.select([lc.fileno()], [], [], 0.1)
        if r:
            lc.handle()


if __name__ == "__main__":
    main()

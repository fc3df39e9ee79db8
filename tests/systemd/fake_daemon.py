#!/usr/bin/env python3
"""A stand-in for mctrackd's sd_notify behaviour (docs/daemon.md), used to prove that
notify_harness.py passes a correct daemon and fails each kind of wrong one.

Correct by default: READY=1 after --ready-delay, STATUS= every --status-every s, WATCHDOG=1
every WatchdogUsec/2 (only if WATCHDOG_PID is our pid, as sd_watchdog_enabled does) until
MCTRACKD_TEST_HANG_AFTER_S elapsed, RELOADING=1 + READY=1 on SIGHUP, STOPPING=1 and exit 0 on
SIGTERM. Each --flag breaks one of these. Unknown arguments (e.g. --config FILE) are ignored.
"""
import argparse
import os
import signal
import socket
import sys
import time

ap = argparse.ArgumentParser()
ap.add_argument("--ready-delay", type=float, default=0.1)
ap.add_argument("--no-ready", action="store_true")
ap.add_argument("--no-watchdog", action="store_true")
ap.add_argument("--watchdog-factor", type=float, default=0.5, help="ping every factor*P")
ap.add_argument("--ignore-hang", action="store_true", help="keep pinging after the hang")
ap.add_argument("--die-on-hang", action="store_true", help="exit 1 at the hang instead")
ap.add_argument("--status-every", type=float, default=0.5)
ap.add_argument("--no-status", action="store_true")
ap.add_argument("--no-reload-ready", action="store_true")
ap.add_argument("--no-stopping", action="store_true")
ap.add_argument("--exit-delay", type=float, default=0.0)
ap.add_argument("--exit-code", type=int, default=0)
ap.add_argument("--notify-from-child", action="store_true", help="READY=1 from a forked pid")
args, _unknown = ap.parse_known_args()

addr = os.environ.get("NOTIFY_SOCKET")
sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
if addr and addr.startswith("@"):
    addr = "\0" + addr[1:]


def notify(text):
    if addr:
        sock.sendto(text.encode(), addr)


period = 0.0
if os.environ.get("WATCHDOG_PID") == str(os.getpid()) and os.environ.get("WATCHDOG_USEC"):
    period = int(os.environ["WATCHDOG_USEC"]) / 1e6
hang_after = float(os.environ.get("MCTRACKD_TEST_HANG_AFTER_S", "inf"))
events = []
signal.signal(signal.SIGHUP, lambda *_: events.append("hup"))
signal.signal(signal.SIGTERM, lambda *_: events.append("term"))

t0 = time.monotonic()
time.sleep(args.ready_delay)
if args.notify_from_child:
    if os.fork() == 0:
        notify("READY=1")
        os._exit(0)
    os.wait()
elif not args.no_ready:
    notify("READY=1")
next_ping = next_status = time.monotonic()
while True:
    now = time.monotonic()
    hung = now - t0 >= hang_after
    if hung and args.die_on_hang:
        sys.exit(1)
    if period and not args.no_watchdog and (not hung or args.ignore_hang) and now >= next_ping:
        notify("WATCHDOG=1")
        next_ping = now + args.watchdog_factor * period
    if not args.no_status and now >= next_status:
        notify("STATUS=5/5 cameras streaming, 30.0 frame sets/s, 1 object tracked%s"
               % (" (hung)" if hung else ""))
        next_status = now + args.status_every
    while events:
        ev = events.pop(0)
        if ev == "hup":
            notify("RELOADING=1\nMONOTONIC_USEC=%d" % (time.clock_gettime(time.CLOCK_MONOTONIC) * 1e6))
            time.sleep(0.05)
            if not args.no_reload_ready:
                notify("READY=1")
        elif ev == "term":
            if not args.no_stopping:
                notify("STOPPING=1")
            time.sleep(args.exit_delay)
            sys.exit(args.exit_code)
    time.sleep(0.01)

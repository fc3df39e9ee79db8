#!/usr/bin/env python3
"""sd_notify test harness: plays the service manager's side of the notify protocol.

Binds an AF_UNIX SOCK_DGRAM socket, runs COMMAND with NOTIFY_SOCKET (and WATCHDOG_USEC /
WATCHDOG_PID = the child's pid when --watchdog-sec is given), records every datagram with its
receive time (s since the child started) and sender pid (SCM_CREDENTIALS), and checks a plan of
steps run in order:

  ready:T        READY=1 arrives (since the child started) within T s of the step's start
  healthy:D      for D s: the child lives; WATCHDOG=1 gaps (window edges included) <= 0.75 P and
                 the mean interval is P/2 within [0.3 P, 0.7 P] (P = WatchdogSec); STATUS= gaps
                 <= 2 s (about one a second)
  reload:T       SIGHUP; RELOADING=1 then READY=1, both within T s
  hang:D         (needs --hang-after S) waits until S + D (D >= 2 P + R): the last WATCHDOG=1
                 is in [S - P, S + R + P), STATUS= keeps coming after that, the child lives
                 (R = time of the first READY=1: the fault counts from the pipeline start)
  term:T         SIGTERM; STOPPING=1 and exit status 0 within T s
  exit:CODE:T    the child exits by itself with CODE within T s
  sleep:D        just wait D s
  kill           SIGKILL the child (no check)

--main-pid-only fails when a datagram comes from another pid (what NotifyAccess=main rejects).
Exit 0 when every step passed, 1 with "FAIL: <step>: <why>" otherwise. Times are monotonic; a
datagram's is the kernel's stamp of its queueing, not when this process got to read it.
"""
import argparse
import json
import os
import signal
import socket
import statistics
import struct
import sys
import tempfile
import threading
import time

SENTINEL = b"\0mct-notify-harness: child reaped"
SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)  # SCM_TIMESTAMPNS is the same value


class Harness:
    def __init__(self, args):
        self.args = args
        self.msgs = []  # (t, pid, [fields])
        self.cond = threading.Condition()
        self.t0 = None
        self.pid = None
        self.status = None  # waitpid status once reaped
        self.t_exit = None
        self.period = args.watchdog_sec
        self.tmp = tempfile.mkdtemp(prefix="mct-notify.")
        self.path = os.path.join(self.tmp, "notify.sock")
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(self.path)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_PASSCRED, 1)
        # The kernel stamps each datagram as it is queued: the times below are the child's
        # sending times even when this process is slow to read them (a loaded machine).
        self.sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
        self.sock.settimeout(0.05)
        self.stop = False

    def now(self):
        return time.monotonic() - self.t0

    # --- child and socket ---------------------------------------------------------------
    def spawn(self):
        env = dict(os.environ, NOTIFY_SOCKET=self.path)
        for kv in self.args.env:
            k, _, v = kv.partition("=")
            env[k] = v
        if self.args.hang_after is not None:
            env["MCTRACKD_TEST_HANG_AFTER_S"] = str(self.args.hang_after)
        log = os.open(self.args.log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self.t0 = time.monotonic()
        pid = os.fork()
        if pid == 0:  # child: WATCHDOG_PID must be our own pid, known only after the fork
            try:
                os.setsid()
                if self.period:
                    env["WATCHDOG_USEC"] = str(int(self.period * 1e6))
                    env["WATCHDOG_PID"] = str(os.getpid())
                os.dup2(log, 1)
                os.dup2(log, 2)
                os.execvpe(self.args.command[0], self.args.command, env)
            finally:
                os._exit(127)
        os.close(log)
        self.pid = pid
        threading.Thread(target=self.receive, daemon=True).start()
        threading.Thread(target=self.reap, daemon=True).start()

    def receive(self):
        # creds + a timespec + up to 16 fds
        cmsg_len = socket.CMSG_SPACE(12) + socket.CMSG_SPACE(16) + socket.CMSG_SPACE(16 * 4)
        while not self.stop:
            try:
                data, anc, _flags, _addr = self.sock.recvmsg(65536, cmsg_len)
            except socket.timeout:
                continue
            t = self.now()
            sender = None
            for level, kind, payload in anc:
                if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(payload) == 16:
                    sec, nsec = struct.unpack("qq", payload)  # CLOCK_REALTIME, as monotonic:
                    t = min(t, sec + nsec * 1e-9 - (time.time() - time.monotonic()) - self.t0)
                elif level == socket.SOL_SOCKET and kind == socket.SCM_CREDENTIALS:
                    sender = int.from_bytes(payload[0:4], sys.byteorder)
                elif level == socket.SOL_SOCKET and kind == socket.SCM_RIGHTS:
                    # systemd-notify's BARRIER=1 passes a pipe; closing it releases the barrier.
                    for i in range(len(payload) // 4):
                        os.close(int.from_bytes(payload[4 * i:4 * i + 4], sys.byteorder))
            if data == SENTINEL and sender == os.getpid():
                with self.cond:  # every datagram the child sent before exiting is recorded
                    self.status, self.t_exit = self.reaped
                    self.cond.notify_all()
                continue
            fields = data.decode("utf-8", "replace").split("\n")
            with self.cond:
                self.msgs.append((t, sender, [f for f in fields if f]))
                self.cond.notify_all()

    def reap(self):
        # The child's datagrams are queued on our socket before it exits; a sentinel queued
        # after its exit marks the point where all of them have been received.
        _, status = os.waitpid(self.pid, 0)
        self.reaped = (status, self.now())
        with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as s:
            s.sendto(SENTINEL, self.path)

    def alive(self):
        with self.cond:
            return self.status is None

    def times(self, field, t_from=0.0, t_to=float("inf")):
        """Queueing times (kernel stamps) of datagrams holding FIELD (e.g. 'READY=1', or 'STATUS=' as a prefix)."""
        with self.cond:
            return [t for t, _, fs in self.msgs if t_from <= t < t_to
                    and any(f == field or (field.endswith("=") and f.startswith(field)) for f in fs)]

    def wait_for(self, pred, deadline):
        """Waits until pred() (called under the lock) is true or the child time reaches deadline."""
        with self.cond:
            while not pred():
                left = deadline - self.now()
                if left <= 0:
                    return False
                self.cond.wait(min(left, 0.05))
            return True

    def sleep_until(self, t):
        while self.now() < t:
            time.sleep(min(0.02, max(0.0, t - self.now())))

    def signal(self, sig):
        if self.alive():
            os.kill(self.pid, sig)

    def cleanup(self):
        if self.alive():
            try:
                os.killpg(self.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.wait_for(lambda: self.status is not None, self.now() + 5)
        self.stop = True
        time.sleep(0.06)  # the receive thread polls self.stop every 50 ms
        self.sock.close()
        os.unlink(self.path)
        os.rmdir(self.tmp)


class StepFailed(Exception):
    pass


def exit_text(status):
    if os.WIFEXITED(status):
        return "exit %d" % os.WEXITSTATUS(status)
    return "killed by signal %d" % os.WTERMSIG(status)


def check_gaps(name, ts, t_from, t_to, max_gap):
    """The longest silence in [t_from, t_to], window edges included, is <= max_gap."""
    edges = [t_from] + ts + [t_to]
    gaps = [b - a for a, b in zip(edges, edges[1:])]
    worst = max(gaps)
    if worst > max_gap:
        at = t_from + sum(gaps[:gaps.index(worst)])
        raise StepFailed("%s: silent for %.2f s from t=%.2f (max %.2f s)" % (name, worst, at, max_gap))
    return worst


def step_ready(h, timeout):
    # Any READY=1 since the child started counts (it may beat the step's start).
    start = h.now()
    if not h.wait_for(lambda: h.status is not None or h.times("READY=1"), start + timeout):
        raise StepFailed("no READY=1 within %.1f s" % timeout)
    if not h.times("READY=1"):
        raise StepFailed("child ended (%s) before READY=1" % exit_text(h.status))
    return "READY=1 at t=%.2f s" % h.times("READY=1")[0]


def step_healthy(h, duration):
    start = h.now()
    h.sleep_until(start + duration)
    end = h.now()
    if not h.alive():
        raise StepFailed("child ended (%s) at t=%.2f" % (exit_text(h.status), h.t_exit))
    notes = []
    if h.period:
        p = h.period
        ts = h.times("WATCHDOG=1", start, end)
        if len(ts) < 2:
            raise StepFailed("%d WATCHDOG=1 in %.1f s (WatchdogSec %.2f s)" % (len(ts), duration, p))
        worst = check_gaps("WATCHDOG=1", ts, start, end, 0.75 * p)
        mean = statistics.mean(b - a for a, b in zip(ts, ts[1:]))
        if not 0.3 * p <= mean <= 0.7 * p:
            raise StepFailed("WATCHDOG=1 mean interval %.3f s, want about WatchdogSec/2 = %.3f s"
                             % (mean, p / 2))
        notes.append("%d WATCHDOG=1, mean interval %.3f s, max gap %.3f s" % (len(ts), mean, worst))
    st = h.times("STATUS=", start, end)
    worst = check_gaps("STATUS=", st, start, end, 2.0)
    notes.append("%d STATUS=, max gap %.2f s" % (len(st), worst))
    return "; ".join(notes)


def step_reload(h, timeout):
    start = h.now()
    h.signal(signal.SIGHUP)

    def done():
        rel = h.times("RELOADING=1", start)
        return bool(rel) and bool(h.times("READY=1", rel[0])) or h.status is not None

    h.wait_for(done, start + timeout)
    rel = h.times("RELOADING=1", start)
    if not rel:
        raise StepFailed("no RELOADING=1 within %.1f s of SIGHUP" % timeout)
    rdy = h.times("READY=1", rel[0])
    if not rdy:
        raise StepFailed("RELOADING=1 at +%.2f s but no READY=1 after it within %.1f s"
                         % (rel[0] - start, timeout))
    return "RELOADING=1 +%.3f s, READY=1 +%.3f s after SIGHUP" % (rel[0] - start, rdy[0] - start)


def step_hang(h, duration):
    s, p = h.args.hang_after, h.period
    if s is None or not p:
        raise StepFailed("hang needs --hang-after and --watchdog-sec")
    if duration < 2 * p + (h.times("READY=1") or [0.0])[0]:
        raise StepFailed("hang:%g must observe >= 2 WatchdogSec + the READY=1 time" % duration)
    if h.now() > s:
        raise StepFailed("step began at t=%.2f, after the hang (t=%.2f): raise --hang-after"
                         % (h.now(), s))
    h.sleep_until(s + duration)
    if not h.alive():
        raise StepFailed("child ended (%s) at t=%.2f; a hung daemon must live on" %
                         (exit_text(h.status), h.t_exit))
    ts = h.times("WATCHDOG=1", 0.0, h.now())
    if not ts:
        raise StepFailed("no WATCHDOG=1 at all")
    last = ts[-1]
    # mctrackd counts the fault from its pipeline start, which lies between exec and READY=1.
    ready = h.times("READY=1")
    late = s + (ready[0] if ready else 0.0) + p
    if last >= late:
        raise StepFailed("WATCHDOG=1 still at t=%.2f, hang at t=%.2f (+ READY=1 time, + WatchdogSec"
                         " %.2f = %.2f)" % (last, s, p, late))
    if last < s - p:
        raise StepFailed("WATCHDOG=1 stopped at t=%.2f, long before the hang at t=%.2f" % (last, s))
    st = h.times("STATUS=", late)
    if not st:
        raise StepFailed("no STATUS= after t=%.2f: status must keep coming while hung" % late)
    return "last WATCHDOG=1 at t=%.2f (hang at %.2f), silent %.2f s, %d STATUS= after" % (
        last, s, h.now() - last, len(st))


def step_term(h, timeout):
    start = h.now()
    h.signal(signal.SIGTERM)
    if not h.wait_for(lambda: h.status is not None, start + timeout):
        raise StepFailed("still running %.1f s after SIGTERM (STOPPING=1 %s)" % (
            timeout, "seen" if h.times("STOPPING=1", start) else "not seen"))
    if not h.times("STOPPING=1", start):
        raise StepFailed("exited (%s) without STOPPING=1" % exit_text(h.status))
    if not (os.WIFEXITED(h.status) and os.WEXITSTATUS(h.status) == 0):
        raise StepFailed("SIGTERM: %s, want exit 0" % exit_text(h.status))
    return "STOPPING=1 +%.3f s, exit 0 +%.3f s after SIGTERM" % (
        h.times("STOPPING=1", start)[0] - start, h.t_exit - start)


def step_exit(h, code, timeout):
    start = h.now()
    if not h.wait_for(lambda: h.status is not None, start + timeout):
        raise StepFailed("still running after %.1f s" % timeout)
    if not (os.WIFEXITED(h.status) and os.WEXITSTATUS(h.status) == int(code)):
        raise StepFailed("%s, want exit %s" % (exit_text(h.status), code))
    return "exit %s at t=%.2f" % (code, h.t_exit)


def step_kill(h):
    h.signal(signal.SIGKILL)
    return "SIGKILL sent"


def run_step(h, step):
    name, *params = step.split(":")
    fns = {"ready": step_ready, "healthy": step_healthy, "reload": step_reload, "hang": step_hang,
           "term": step_term, "sleep": lambda hh, d: hh.sleep_until(hh.now() + float(d)) or "",
           "exit": lambda hh, c, t: step_exit(hh, c, float(t)), "kill": step_kill}
    if name not in fns:
        raise SystemExit("notify_harness: unknown step '%s'" % step)
    args = [float(x) for x in params] if name not in ("exit", "sleep") else params
    return fns[name](h, *args)


def check_senders(h):
    with h.cond:
        other = [(t, pid, fs) for t, pid, fs in h.msgs if pid != h.pid]
    if other:
        t, pid, fs = other[0]
        raise StepFailed("%d datagram(s) not from the main pid %d, first at t=%.2f from pid %s: %s"
                         % (len(other), h.pid, t, pid, fs))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--watchdog-sec", type=float, default=0.0, help="set WATCHDOG_USEC/PID")
    ap.add_argument("--hang-after", type=float, help="set MCTRACKD_TEST_HANG_AFTER_S")
    ap.add_argument("--env", action="append", default=[], help="K=V for the child")
    ap.add_argument("--log", default=os.devnull, help="child stdout+stderr")
    ap.add_argument("--record", help="write every datagram as JSON lines here")
    ap.add_argument("--main-pid-only", action="store_true")
    ap.add_argument("--plan", nargs="+", required=True)
    ap.add_argument("command", nargs="+")
    args = ap.parse_args()
    h = Harness(args)
    h.spawn()
    failed = None
    try:
        for step in args.plan:
            try:
                print("ok: %s: %s" % (step, run_step(h, step)), flush=True)
            except StepFailed as e:
                failed = "%s: %s" % (step, e)
                break
        if failed is None and args.main_pid_only:
            try:
                check_senders(h)
            except StepFailed as e:
                failed = "main-pid-only: %s" % e
    finally:
        h.cleanup()
        if args.record:
            with open(args.record, "w") as f:
                for t, pid, fs in h.msgs:
                    f.write(json.dumps({"t": round(t, 4), "pid": pid, "fields": fs}) + "\n")
    kinds = {}
    for _, _, fs in h.msgs:
        for fld in fs:
            k = fld.split("=", 1)[0]
            kinds[k] = kinds.get(k, 0) + 1
    print("datagrams: %d %s" % (len(h.msgs), json.dumps(kinds, sort_keys=True)))
    if failed:
        print("FAIL: " + failed, flush=True)
        return 1
    print("PASS")
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""Helpers of bench/small_markers_rendered.sh and tests/cli/small_markers.sh (issue 9, item 4).

scene IN OUT --scale K --blur S --noise N --gamma G: a simulate scene with every marker's size
and position scaled by K (the prism shrunk about its centre) and the render chain's blur, noise
and gamma set.
eval --name N --exit RC --detections D --summary S --accuracy A [--out FILE]: one JSON line
with the item's figures and the targets missed ("failures"), also written to FILE.
"""
import argparse
import json

import yaml

# Issue 9, item 4: every frame set with >= 1 detected marker posed within 1 deg or dropped and
# counted (<= 5 % dropped), cameras <= 2 mm, configuration <= 0.4 mm.
MAX_DROPPED = 0.05
MAX_FRAME_DEG = 1.0
MAX_CAMERA_MM = 2.0
MAX_CONFIGURATION_MM = 0.4


def scene(a):
    s = yaml.safe_load(open(a.input))
    for o in s["objects"]:
        for m in o["markers"]:
            m["size"] *= a.scale
            m["object_from_marker"]["t"] = [a.scale * v for v in m["object_from_marker"]["t"]]
    s["render"]["blur_sigma_px"] = a.blur
    s["render"]["noise_sigma"] = a.noise
    s["render"]["gamma"] = a.gamma
    yaml.safe_dump(s, open(a.output, "w"))


def frames_with_detections(path):
    frames, n = set(), 0
    with open(path) as f:
        next(f)  # header
        for line in f:
            if not line.strip():
                continue
            r = json.loads(line)
            k = sum(len(m) for m in r.get("cameras", {}).values())
            if k:
                frames.add(r["frame"])
                n += k
    return len(frames), n


def evaluate(a):
    seen, detections = frames_with_detections(a.detections)
    out = {"name": a.name, "exit": a.exit, "frames_with_detections": seen, "detections": detections}
    failures = []
    try:
        s = json.load(open(a.summary))
    except (OSError, ValueError):
        s = None
    acc = json.load(open(a.accuracy))
    if isinstance(acc, list):  # the rigid object was split into several (report per object)
        out["objects"] = [o["accuracy"]["markers"] for o in acc]
        acc = None
    if s is None or acc is None:
        out["error"] = ("no recalibration" if s is None else
                        f"split into {len(out['objects'])} objects" if "objects" in out else
                        "no accuracy report")
        failures.append(out["error"])
    else:
        c = s.get("certificate", {})
        posed = s["frames_posed"]
        dropped = max(0, seen - posed)
        over = acc["object_rotation_over_1deg"]
        out.update({
            "frames_posed": posed,
            "frames_dropped": dropped,
            "dropped_fraction": round(dropped / seen, 4) if seen else None,
            "certificate_dropped": c.get("frames_dropped"),
            "frames_over_1deg": over,
            "worst_frame_deg": round(acc["object_rotation_max_deg"], 3),
            "camera_mm": round(acc["camera_translation_mm"], 3),
            "configuration_mm": round(acc["configuration_mm"], 4),
            "scale_error_pct": round(acc["scale_error"] * 100, 4),
            "final_rms_px": round(s["final_rms_px"], 3),
            "noise_px": c.get("noise_px"),
            "verdict": c.get("verdict"),
            "reasons": c.get("reasons"),
        })
        if c.get("frames_dropped") != dropped:
            failures.append(f"certificate counts {c.get('frames_dropped')} dropped, not {dropped}")
        if dropped > MAX_DROPPED * seen:
            failures.append(f"{dropped} of {seen} frame sets dropped (> 5 %)")
        if over > 0:
            failures.append(f"{over} posed frame sets > 1 deg off")
        if acc["camera_translation_mm"] > MAX_CAMERA_MM:
            failures.append(f"cameras {acc['camera_translation_mm']:.2f} mm (> 2)")
        if acc["configuration_mm"] > MAX_CONFIGURATION_MM:
            failures.append(f"configuration {acc['configuration_mm']:.3f} mm (> 0.4)")
    out["failures"] = failures
    print(json.dumps(out))
    if a.out:
        json.dump(out, open(a.out, "w"))


def main():
    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest="cmd", required=True)
    sc = sub.add_parser("scene")
    sc.add_argument("input")
    sc.add_argument("output")
    sc.add_argument("--scale", type=float, default=0.5)
    sc.add_argument("--blur", type=float, default=0.8)
    sc.add_argument("--noise", type=float, default=2.0)
    sc.add_argument("--gamma", type=float, default=1.0)
    ev = sub.add_parser("eval")
    ev.add_argument("--name", required=True)
    ev.add_argument("--exit", type=int, default=0)
    ev.add_argument("--detections", required=True)
    ev.add_argument("--summary", required=True)
    ev.add_argument("--accuracy", required=True)
    ev.add_argument("--out")
    a = p.parse_args()
    scene(a) if a.cmd == "scene" else evaluate(a)


if __name__ == "__main__":
    main()

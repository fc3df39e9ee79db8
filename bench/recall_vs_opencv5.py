#!/usr/bin/env python3
"""Recall / false positives / speed of mctrack's detector against PyPI OpenCV 5.x's ArucoDetector.

Runs in the venv that bench/recall_vs_opencv5.sh makes (opencv-contrib-python-headless pinned
there). Inputs: a layout-A image folder (<camera index>/<frame>.png), our detections of it (format B) and,
for simulated sets, the truth (format B from `mctrack simulate --corners exact --corner-noise 0`).
Without truth (real images) a detection counts as true when its id is in --true-ids (the known
board) and it is the only detection of that id in its image; every other detection is false.
A detection matches a truth marker of its id when all 4 corners are within 3 px.
Prints one JSON object: per detector and marker-size bin (side in px from the truth / the
detection) true positives, false positives and, for OpenCV, single-threaded ms per image.
"""
import argparse
import json
import os
import sys
import time

import cv2
import numpy as np

BINS = [(0, 6), (6, 10), (10, 15), (15, 25), (25, 1e9)]
BIN_NAMES = ["<6", "6-10", "10-15", "15-25", "25+"]


def side_px(c):
    c = np.asarray(c, float)
    return float(np.mean([np.linalg.norm(c[(i + 1) % 4] - c[i]) for i in range(4)]))


def bin_of(s):
    for k, (lo, hi) in enumerate(BINS):
        if lo <= s < hi:
            return k
    return len(BINS) - 1


def read_jsonl(path):
    """{(camera_id, frame): [(id, 4x2 corners)]}, camera ids in header order."""
    out, cams = {}, []
    with open(path) as f:
        head = json.loads(f.readline())
        cams = [c["id"] for c in head["cameras"]]
        for line in f:
            if not line.strip():
                continue
            j = json.loads(line)
            for cam, dets in j["cameras"].items():
                out[(cam, j["frame"])] = [(d["id"], np.asarray(d["corners"], float)) for d in dets]
    return out, cams


def opencv_setups(dictionary):
    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
    default = cv2.aruco.DetectorParameters()
    small = cv2.aruco.DetectorParameters()
    # "Set up for small markers": more bits per module, more threshold windows, smaller quads.
    small.perspectiveRemovePixelPerCell = 8
    small.adaptiveThreshWinSizeMin = 3
    small.adaptiveThreshWinSizeMax = 23
    small.adaptiveThreshWinSizeStep = 4
    small.minMarkerPerimeterRate = 0.02
    return {"opencv5_default": (d, default), "opencv5_small": (d, small)}


def score(dets, truth, true_ids, stats):
    """Adds one image's tp/fp per bin into stats (lists indexed by bin)."""
    used = set()
    if truth is not None:
        for (tid, tc) in truth:
            stats["visible"][bin_of(side_px(tc))] += 1
    for k, (mid, c) in enumerate(dets):
        hit = None
        if truth is not None:
            for t, (tid, tc) in enumerate(truth):
                if tid == mid and t not in used and np.max(np.linalg.norm(c - tc, axis=1)) <= 3.0:
                    hit = t
                    break
        else:
            same = sum(1 for (i, _) in dets if i == mid)
            if mid in true_ids and same == 1:
                hit = mid
        if hit is not None:
            used.add(hit)
            s = side_px(truth[hit][1]) if truth is not None else side_px(c)
            stats["tp"][bin_of(s)] += 1
        else:
            stats["fp"][bin_of(side_px(c))] += 1


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--images", required=True, help="layout-A folder <camera index>/<frame>.png")
    ap.add_argument("--ours", required=True, help="our detections (format B)")
    ap.add_argument("--truth", help="exact corners (format B); else --true-ids")
    ap.add_argument("--true-ids", default="", help="e.g. 0-9: ids on the board (real images)")
    ap.add_argument("--dictionary", required=True, help="e.g. DICT_4X4_50")
    ap.add_argument("--inverted", action="store_true")
    ap.add_argument("--every", type=int, default=1, help="use every n-th frame")
    ap.add_argument("--name", default="")
    ap.add_argument("--no-opencv", action="store_true", help="score ours only (quick re-runs)")
    a = ap.parse_args()
    cv2.setNumThreads(1)
    ours, cams = read_jsonl(a.ours)
    truth = read_jsonl(a.truth)[0] if a.truth else None
    true_ids = set()
    for part in filter(None, a.true_ids.split(",")):
        lo, _, hi = part.partition("-")
        true_ids.update(range(int(lo), int(hi or lo) + 1))
    setups = opencv_setups(a.dictionary)
    for _, p in setups.values():
        p.detectInvertedMarker = a.inverted
    detectors = {} if a.no_opencv else {
        n: cv2.aruco.ArucoDetector(d, p) for n, (d, p) in setups.items()}
    zero = lambda: [0] * len(BINS)
    stats = {n: {"tp": zero(), "fp": zero(), "visible": zero(), "seconds": 0.0}
             for n in ["ours"] + list(detectors)}
    images = 0
    for k, cam in enumerate(cams):  # layout A: camera folders 0, 1, ... in header order
        folder = os.path.join(a.images, str(k))
        frames = sorted(int(f[:-4]) for f in os.listdir(folder) if f.endswith(".png"))
        for n in frames[:: a.every]:
            gray = cv2.imread(os.path.join(folder, f"{n}.png"), cv2.IMREAD_GRAYSCALE)
            t = truth.get((cam, n), []) if truth is not None else None
            images += 1
            score(ours.get((cam, n), []), t, true_ids, stats["ours"])
            for name, det in detectors.items():
                t0 = time.process_time()  # CPU time: the machine is shared
                corners, ids, _ = det.detectMarkers(gray)
                stats[name]["seconds"] += time.process_time() - t0
                dets = [] if ids is None else [
                    (int(i), np.asarray(c, float).reshape(4, 2)) for c, i in zip(corners, ids.ravel())]
                score(dets, t, true_ids, stats[name])
    for n, s in stats.items():
        s["ms_per_image"] = 1e3 * s.pop("seconds") / max(images, 1) if n != "ours" else None
        s["tp_total"], s["fp_total"] = sum(s["tp"]), sum(s["fp"])
    print(json.dumps({"name": a.name, "opencv": cv2.__version__, "images": images,
                      "bins": BIN_NAMES, "stats": stats}))


if __name__ == "__main__":
    sys.exit(main())

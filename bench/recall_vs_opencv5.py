#!/usr/bin/env python3
"""Recall / false positives / speed of mctrack's detector against PyPI OpenCV 5.x's ArucoDetector.

Runs in the venv that bench/recall_vs_opencv5.sh makes (opencv-contrib-python-headless pinned
there). Inputs: a layout-A image folder (<camera index>/<frame>.png), our detections of it (format B) and,
for simulated sets, the truth (format B from `mctrack simulate --corners exact --corner-noise 0`).
Without truth (real images) a detection counts as true when its id is in --true-ids (the known
board) and it is the only detection of that id in its image; every other detection is false.
A detection matches a truth marker of its id when all 4 corners are within 3 px.
Prints one JSON object: per detector and marker-size bin (side in px from the truth / the
detection) true positives, false positives and, for OpenCV, single-threaded ms per image; with
truth also per view-angle bin (angle between the marker's normal and the line of sight to its
centre, from the exact corners' pose: undistorted, IPPE_SQUARE).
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
ANGLES = [(0, 30), (30, 50), (50, 70), (70, 1e9)]
ANGLE_NAMES = ["0-30", "30-50", "50-70", "70+"]


def side_px(c):
    c = np.asarray(c, float)
    return float(np.mean([np.linalg.norm(c[(i + 1) % 4] - c[i]) for i in range(4)]))


def bin_of(s):
    for k, (lo, hi) in enumerate(BINS):
        if lo <= s < hi:
            return k
    return len(BINS) - 1


def angle_bin_of(a):
    for k, (lo, hi) in enumerate(ANGLES):
        if lo <= a < hi:
            return k
    return len(ANGLES) - 1


def view_angle_deg(c, cam):
    """Angle (deg) between the marker normal and the line of sight to its centre; the pose from
    the exact corners (a unit square: the angle does not depend on the size)."""
    K = np.array([[cam["K"][0], 0, cam["K"][2]], [0, cam["K"][1], cam["K"][3]], [0, 0, 1]])
    pts = np.asarray(c, float).reshape(-1, 1, 2)
    if "fisheye" in cam["model"]:
        n = cv2.fisheye.undistortPoints(pts, K, np.asarray(cam["dist"][:4], float))
    else:
        n = cv2.undistortPoints(pts, K, np.asarray(cam["dist"], float))
    obj = np.array([[-0.5, 0.5, 0], [0.5, 0.5, 0], [0.5, -0.5, 0], [-0.5, -0.5, 0]], float)
    ok, rvec, tvec = cv2.solvePnP(obj, n.reshape(4, 2), np.eye(3), None,
                                  flags=cv2.SOLVEPNP_IPPE_SQUARE)
    if not ok:
        return 90.0
    normal = cv2.Rodrigues(rvec)[0][:, 2]
    t = tvec.ravel()
    return float(np.degrees(np.arccos(min(1.0, abs(normal @ t) / np.linalg.norm(t)))))


def read_jsonl(path, with_angles=False):
    """{(camera_id, frame): [(id, 4x2 corners[, view angle])]}, camera ids in header order."""
    out, cams = {}, []
    with open(path) as f:
        head = json.loads(f.readline())
        cams = [c["id"] for c in head["cameras"]]
        by_id = {c["id"]: c for c in head["cameras"]}
        for line in f:
            if not line.strip():
                continue
            j = json.loads(line)
            for cam, dets in j["cameras"].items():
                out[(cam, j["frame"])] = [
                    (d["id"], np.asarray(d["corners"], float))
                    + ((view_angle_deg(d["corners"], by_id[cam]),) if with_angles else ())
                    for d in dets]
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
        for (tid, tc, ang) in truth:
            stats["visible"][bin_of(side_px(tc))] += 1
            stats["visible_angle"][angle_bin_of(ang)] += 1
    for k, (mid, c) in enumerate(dets):
        hit = None
        if truth is not None:
            for t, (tid, tc, _) in enumerate(truth):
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
            if truth is not None:
                stats["tp_angle"][angle_bin_of(truth[hit][2])] += 1
        else:
            stats["fp"][bin_of(side_px(c))] += 1


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--images", required=True, help="layout-A folder <camera index>/<frame>.png")
    ap.add_argument("--ours", required=True, help="our detections (format B)")
    ap.add_argument("--ours-rescue", help="our detections with --rescue-rejected (format B)")
    ap.add_argument("--ours-cpu", default="", help="CPU seconds of `mctrack detect --threads 1`"
                    " runs, NAME=S,...: gives their ms per image (PNG decoding and start included)")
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
    mine = {"ours": ours}
    if a.ours_rescue:
        mine["ours_rescue"] = read_jsonl(a.ours_rescue)[0]
    truth = read_jsonl(a.truth, with_angles=True)[0] if a.truth else None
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
    zero_a = lambda: [0] * len(ANGLES)
    stats = {n: {"tp": zero(), "fp": zero(), "visible": zero(), "tp_angle": zero_a(),
                 "visible_angle": zero_a(), "seconds": 0.0}
             for n in list(mine) + list(detectors)}
    images, all_images, decode_s = 0, 0, 0.0  # all_images: what `mctrack detect` read
    for k, cam in enumerate(cams):  # layout A: camera folders 0, 1, ... in header order
        folder = os.path.join(a.images, str(k))
        frames = sorted(int(f[:-4]) for f in os.listdir(folder) if f.endswith(".png"))
        all_images += len(frames)
        for n in frames[:: a.every]:
            t0 = time.process_time()
            gray = cv2.imread(os.path.join(folder, f"{n}.png"), cv2.IMREAD_GRAYSCALE)
            decode_s += time.process_time() - t0
            t = truth.get((cam, n), []) if truth is not None else None
            images += 1
            for name, dets in mine.items():
                score(dets.get((cam, n), []), t, true_ids, stats[name])
            for name, det in detectors.items():
                t0 = time.process_time()  # CPU time: the machine is shared
                corners, ids, _ = det.detectMarkers(gray)
                stats[name]["seconds"] += time.process_time() - t0
                dets = [] if ids is None else [
                    (int(i), np.asarray(c, float).reshape(4, 2)) for c, i in zip(corners, ids.ravel())]
                score(dets, t, true_ids, stats[name])
    cpu = dict((k, float(v)) for k, _, v in (p.partition("=") for p in a.ours_cpu.split(",") if p))
    for n, s in stats.items():
        sec, count = s.pop("seconds"), images
        if n not in detectors:  # `mctrack detect` read every image, --every thins the scoring
            sec, count = cpu.get(n), all_images
        s["ms_per_image"] = 1e3 * sec / max(count, 1) if sec is not None else None
        s["tp_total"], s["fp_total"] = sum(s["tp"]), sum(s["fp"])
    print(json.dumps({"name": a.name, "opencv": cv2.__version__, "images": images,
                      "dictionary": a.dictionary, "bins": BIN_NAMES, "angle_bins": ANGLE_NAMES,
                      "png_decode_ms_per_image": 1e3 * decode_s / max(images, 1),
                      "stats": stats}))


if __name__ == "__main__":
    sys.exit(main())

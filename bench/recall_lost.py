#!/usr/bin/env python3
"""The truth markers PyPI OpenCV 5.x set up for small markers finds and our detections miss.

Runs in bench/recall_vs_opencv5.sh's venv. Writes one line per such marker, "camera_index frame
id x0 y0 x1 y1 x2 y2 x3 y3 view_angle_deg side_px" (the truth's corners), the input of
bench_recall_stages (which replays our pipeline stage by stage on them).
Usage: recall_lost.py IMAGES TRUTH OURS DICTIONARY OUT
"""
import os
import sys

import cv2
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import recall_vs_opencv5 as R  # noqa: E402


def matched(dets, truth):
    """Truth indices matched by dets (id and all 4 corners within 3 px, each truth once)."""
    used = set()
    for mid, c in dets:
        for t, (tid, tc, _) in enumerate(truth):
            if tid == mid and t not in used and np.max(np.linalg.norm(c - tc, axis=1)) <= 3.0:
                used.add(t)
                break
    return used


def main():
    images, truth_path, ours_path, dictionary, out_path = sys.argv[1:6]
    cv2.setNumThreads(1)
    truth, cams = R.read_jsonl(truth_path, with_angles=True)
    ours = R.read_jsonl(ours_path)[0]
    d, p = R.opencv_setups(dictionary)["opencv5_small"]
    det = cv2.aruco.ArucoDetector(d, p)
    found5 = found_ours = lost = 0
    with open(out_path, "w") as f:
        for k, cam in enumerate(cams):
            folder = os.path.join(images, str(k))
            for n in sorted(int(x[:-4]) for x in os.listdir(folder) if x.endswith(".png")):
                gray = cv2.imread(os.path.join(folder, f"{n}.png"), cv2.IMREAD_GRAYSCALE)
                tr = truth.get((cam, n), [])
                corners, ids, _ = det.detectMarkers(gray)
                d5 = [] if ids is None else [
                    (int(i), np.asarray(c, float).reshape(4, 2)) for c, i in zip(corners, ids.ravel())]
                m5, mo = matched(d5, tr), matched(ours.get((cam, n), []), tr)
                found5, found_ours = found5 + len(m5), found_ours + len(mo)
                for t in sorted(m5 - mo):
                    lost += 1
                    tid, tc, ang = tr[t]
                    f.write(f"{k} {n} {tid} " + " ".join(f"{v:.4f}" for v in tc.ravel())
                            + f" {ang:.1f} {R.side_px(tc):.2f}\n")
    print(f"opencv5 small {found5}, ours {found_ours}, lost {lost}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())

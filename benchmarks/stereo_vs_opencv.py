"""Stereo LED tracking speed: jvtrack's jitted pipeline vs the same pipeline in OpenCV.

    python benchmarks/stereo_vs_opencv.py [--pairs 120] [--repeats 3]

Frames: the simulator's tracing path at 1280 x 720 (with its three hidden-LED events), in
memory. jvtrack: ``pipeline.track_sequence`` (search windows, whole-frame acquisition only to
acquire or re-acquire). OpenCV, written here, the same steps: max(R, G, B), cv2.threshold
(TOZERO, 7.1), cv2.GaussianBlur, cv2.connectedComponentsWithStats, the size filter, cv2.moments
per blob of max(v - theta_C, 0) on the unfiltered v (7.3, jvtrack's weights), the mean color
(cv2.mean with the blob's mask) and (7.2), cv2.undistortPoints + epipolar distances,
cv2.triangulatePoints, the same post-processing and tip; run twice: on the whole frame every
pair, and with the same 48 px search windows and whole-frame fallback as jvtrack. Pairs per
second are the median of ``--repeats`` timed runs in this one process; OpenCV is limited to one
thread (cv2.setNumThreads(1)) and jvtrack runs as XLA schedules it. End to end from two video
files: ``benchmarks/stereo_video.py``.
"""
import argparse
import statistics
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from jvtrack.stereo import pipeline, simulate, table

sys.path.insert(0, str(Path(__file__).resolve().parent))
import run_record  # noqa: E402

THRESH, MIN_AREA, MAX_AREA, EPI_TOL, WINDOW = 100.0, 6, 1500, 2.0, 48
CENTER_FLOOR = float(pipeline.default_params().center_floor)  # jvtrack's theta_C, as it ships
HEIGHT = (-5.0, 600.0)
SPREAD = 120.0


class OpenCVTracker:
    """The pipeline of jvtrack.stereo.pipeline with OpenCV calls (numpy glue)."""

    def __init__(self, stereo_rig, T_table_left, tip_offset, *, windows,
                 center_floor=CENTER_FLOOR):
        self.k = [np.array([[i[0], 0, i[2]], [0, i[1], i[3]], [0, 0, 1.0]])
                  for i in stereo_rig.intrinsics]
        self.d = [np.asarray(i[4:]) for i in stereo_rig.intrinsics]
        self.p1 = np.hstack([np.eye(3), np.zeros((3, 1))])
        self.p2 = np.hstack([stereo_rig.R, stereo_rig.T[:, None]])
        tx = np.array([[0, -stereo_rig.T[2], stereo_rig.T[1]], [stereo_rig.T[2], 0,
                       -stereo_rig.T[0]], [-stereo_rig.T[1], stereo_rig.T[0], 0]])
        self.f = np.linalg.inv(self.k[1]).T @ tx @ stereo_rig.R @ np.linalg.inv(self.k[0])
        self.m = T_table_left
        self.tip_offset = tip_offset
        self.windows = windows
        self.center_floor = center_floor  # THRESH: the plain pipeline's value above threshold
        self.uv = None

    def _blobs(self, img, origin):
        v = img.max(axis=2)
        _, ith = cv2.threshold(v, THRESH - 1, 0, cv2.THRESH_TOZERO)
        g = cv2.GaussianBlur(ith.astype(np.float32), (7, 7), 1.0)
        mask = (g >= THRESH / 2).astype(np.uint8)
        n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        out = []
        h, w = mask.shape
        for k in range(1, n):
            x, y, bw, bh, area = stats[k]
            if not MIN_AREA <= area <= MAX_AREA:
                continue
            if self.windows and origin is not None and (x == 0 or y == 0 or x + bw == w
                                                         or y + bh == h):
                continue
            sub = labels[y:y + bh, x:x + bw] == k
            above = np.maximum(v[y:y + bh, x:x + bw].astype(np.float32) - self.center_floor, 0)
            mom = cv2.moments(np.where(sub, above, 0).astype(np.float32))
            if mom["m00"] <= 0:
                continue
            mean = cv2.mean(img[y:y + bh, x:x + bw], sub.astype(np.uint8))[:3]
            r, gg, b = mean
            color = int(np.argmax([r * r - gg * b, gg * gg - r * b, b * b - gg * r]))
            oy, ox = (0, 0) if origin is None else origin
            out.append((x + mom["m10"] / mom["m00"] + ox, y + mom["m01"] / mom["m00"] + oy,
                        color))
        return out

    def _candidates(self, img, cam):
        if self.uv is None:
            return self._blobs(img, None)
        h, w = img.shape[:2]
        found = {}
        for x, y in self.uv[cam]:
            oy = int(np.clip(round(y - (WINDOW - 1) / 2), 0, h - WINDOW))
            ox = int(np.clip(round(x - (WINDOW - 1) / 2), 0, w - WINDOW))
            for b in self._blobs(img[oy:oy + WINDOW, ox:ox + WINDOW], (oy, ox)):
                found[(round(b[0], 3), round(b[1], 3))] = b
        return list(found.values())

    def _analyze(self, cl, cr):
        if not cl or not cr:
            return None
        pl = np.array([c[:2] for c in cl], np.float64)
        pr = np.array([c[:2] for c in cr], np.float64)
        ul = cv2.undistortPoints(pl[:, None], self.k[0], self.d[0], P=self.k[0]).reshape(-1, 2)
        ur = cv2.undistortPoints(pr[:, None], self.k[1], self.d[1], P=self.k[1]).reshape(-1, 2)
        lines_r = cv2.computeCorrespondEpilines(ul[:, None], 1, self.f).reshape(-1, 3)
        lines_l = cv2.computeCorrespondEpilines(ur[:, None], 2, self.f).reshape(-1, 3)
        pairs = []
        for i, a in enumerate(cl):
            for j, b in enumerate(cr):
                if a[2] != b[2]:
                    continue
                d = 0.5 * (abs(lines_r[i] @ [*ur[j], 1]) + abs(lines_l[j] @ [*ul[i], 1]))
                if d < EPI_TOL:
                    pairs.append((i, j, a[2]))
        if not pairs:
            return None
        il = [p[0] for p in pairs]
        ir = [p[1] for p in pairs]
        nl = cv2.undistortPoints(pl[il][:, None], self.k[0], self.d[0]).reshape(-1, 2)
        nr = cv2.undistortPoints(pr[ir][:, None], self.k[1], self.d[1]).reshape(-1, 2)
        xh = cv2.triangulatePoints(self.p1, self.p2, nl.T, nr.T)
        pts = (xh[:3] / xh[3]).T @ self.m[:3, :3].T + self.m[:3, 3]
        keep = (pts[:, 2] >= HEIGHT[0]) & (pts[:, 2] <= HEIGHT[1])
        if not keep.any():
            return None
        avg = np.median(pts[keep], axis=0)
        keep &= np.linalg.norm(pts - avg, axis=-1) <= SPREAD
        leds, uv = [], ([], [])
        for c in range(3):
            idx = [k for k in range(len(pairs)) if keep[k] and pairs[k][2] == c]
            if len(idx) != 1:
                return None
            leds.append(pts[idx[0]])
            uv[0].append(pl[il[idx[0]]])
            uv[1].append(pr[ir[idx[0]]])
        leds = np.array(leds)
        t = np.cross(leds[0] - leds[1], leds[0] - leds[2])
        return leds, leds.mean(0) + self.tip_offset * t / np.linalg.norm(t), np.array(uv)

    def __call__(self, left, right):
        res = None
        if self.uv is not None:
            res = self._analyze(self._candidates(left, 0), self._candidates(right, 1))
        if res is None:
            self.uv = None
            res = self._analyze(self._blobs(left, None), self._blobs(right, None))
        if self.windows:
            self.uv = None if res is None else res[2]
        return res


def timed(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, statistics.median(times)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=120)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", metavar="FILE", help="also write the numbers and the run here")
    args = ap.parse_args()
    context = run_record.start()
    cv2.setNumThreads(1)
    scene = simulate.default_scene()
    renderer = simulate.Renderer(scene, seed=0)
    reg = table.register(scene.rig, *renderer.registration_pair(), layout=scene.layout)
    rot, tip, _ = simulate.tracing_path(n=args.pairs)
    hidden = simulate.default_hidden(args.pairs)
    truth = simulate.truth(scene, rot, tip, hidden=hidden)
    lefts, rights = renderer.sequence(rot, tip, hidden)
    d = scene.holder.tip_offset
    geom = pipeline.make_geometry(scene.rig, T_table_left=reg.T_table_left, tip_offset=d)
    n = args.pairs
    print(f"{n} pairs of 1280x720 in memory; median of {args.repeats} runs")

    t0 = time.perf_counter()
    pipeline.track_sequence(lefts[:2], rights[:2], geom)
    print(f"jvtrack compile: {time.perf_counter() - t0:.1f} s")
    pose, tj = timed(lambda: pipeline.track_sequence(lefts, rights, geom), args.repeats)
    err = np.linalg.norm(pose.leds - truth.leds, axis=-1)[pose.ok]
    results = {"jvtrack (windows)": (n / tj, pose.ok.mean(), np.sqrt(np.mean(err**2)))}
    for name, windows in (("OpenCV whole frame", False), ("OpenCV windows", True)):
        def run(windows=windows):
            tr = OpenCVTracker(scene.rig, reg.T_table_left, d, windows=windows)
            return [tr(lefts[i], rights[i]) for i in range(n)]
        outs, tc = timed(run, args.repeats)
        ok = np.array([o is not None for o in outs])
        e = np.concatenate([np.linalg.norm(o[0] - truth.leds[i], axis=-1)
                            for i, o in enumerate(outs) if o is not None])
        results[name] = (n / tc, ok.mean(), np.sqrt(np.mean(e**2)))
    print(f"{'pipeline':<22} {'pairs/s':>9} {'tracked':>8} {'LED RMS mm':>11}")
    for name, (pps, okf, rms) in results.items():
        print(f"{name:<22} {pps:9.1f} {okf:8.3f} {rms:11.3f}")
    base = results["jvtrack (windows)"][0]
    for name in ("OpenCV whole frame", "OpenCV windows"):
        print(f"jvtrack / {name}: {base / results[name][0]:.2f}x")

    sys.stdout.flush()
    if args.json:
        run_record.write(args.json, context, {
            "pairs": n, "pipelines": {name: {"pairs_per_s": pps, "tracked": float(okf),
                                             "led_rms_mm": float(rms)}
                                      for name, (pps, okf, rms) in results.items()}})


if __name__ == "__main__":
    main()

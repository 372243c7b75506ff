"""The localization-precision experiment of 7.4.3, in simulation.

The scalpel rides a straight track: 14 stops ``spacing`` mm apart (the text's "20cm interval"
cannot fit 14 stops on the table; 15 mm, a 195 mm track, is the default), at nine track
positions over the table and two tilts of the holder. Each stop is one stereo pair, tracked
from scratch (whole-frame acquisition). Per light and track: a 3D line fitted to the 14 points
(total least squares: the centroid and the principal direction), and the mean absolute and the
standard deviation of the points' distances to it (Tables 7.1, 7.2); the simulation also knows
the true error (distance to the true LED position).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from jvtrack.stereo import pipeline, simulate

PAPER_TABLE_7_1_CM = {  # mean absolute distance to the fitted line, cm: angle -> light -> P1..9
    1: {"R": [0.082, 0.072, 0.052, 0.083, 0.067, 0.066, 0.050, 0.048, 0.078],
        "G": [0.065, 0.081, 0.066, 0.079, 0.064, 0.053, 0.075, 0.082, 0.054],
        "B": [0.068, 0.080, 0.081, 0.100, 0.076, 0.094, 0.087, 0.073, 0.095]},
    2: {"R": [0.069, 0.051, 0.060, 0.063, 0.077, 0.055, 0.058, 0.056, 0.055],
        "G": [0.069, 0.058, 0.053, 0.062, 0.064, 0.059, 0.054, 0.055, 0.053],
        "B": [0.049, 0.057, 0.069, 0.063, 0.066, 0.054, 0.064, 0.064, 0.061]},
}
PAPER_TABLE_7_2_CM = {  # standard deviation of the distances, cm
    1: {"R": [0.055, 0.042, 0.021, 0.049, 0.044, 0.036, 0.021, 0.038, 0.042],
        "G": [0.035, 0.039, 0.038, 0.037, 0.036, 0.028, 0.031, 0.051, 0.026],
        "B": [0.030, 0.045, 0.039, 0.051, 0.050, 0.047, 0.040, 0.052, 0.058]},
    2: {"R": [0.032, 0.025, 0.021, 0.026, 0.035, 0.033, 0.037, 0.042, 0.026],
        "G": [0.050, 0.032, 0.044, 0.038, 0.030, 0.036, 0.015, 0.028, 0.027],
        "B": [0.024, 0.025, 0.024, 0.036, 0.045, 0.035, 0.032, 0.040, 0.035]},
}
PAPER_OVERALL_CM = {"mean": 0.066, "std": 0.036}

# nine track centers (table mm) and two tilts: angle 1 less facing the cameras (40 degrees),
# angle 2 more (10 degrees), as the text's angle 1 gave the larger errors
POSITIONS = np.array([[x, y] for y in (-60.0, -150.0, -240.0) for x in (150.0, 250.0, 350.0)])
TILTS_DEG = (40.0, 10.0)


class Precision(NamedTuple):
    """Per angle A, position P, light L (red, green, blue): errors in mm."""

    fit_mean: np.ndarray  # (A, P, 3) mean |distance to the fitted line|
    fit_std: np.ndarray  # (A, P, 3) standard deviation of the distances
    true_mean: np.ndarray  # (A, P, 3) mean |measured - true|
    true_std: np.ndarray  # (A, P, 3)
    tracked: np.ndarray  # (A, P) stops tracked (of ``stops``)


def line_distances(points):
    """Distances (N,) of points (N, 3) to their total-least-squares line."""
    c = points.mean(0)
    _, _, vt = np.linalg.svd(points - c)
    d = points - c
    return np.linalg.norm(d - np.outer(d @ vt[0], vt[0]), axis=-1)


def track_poses(position, tilt_deg, *, stops=14, spacing=15.0, height=30.0):
    """Holder rotations (S, 3, 3) and tips (S, 3) along a track in +X through ``position``."""
    s = (np.arange(stops) - (stops - 1) / 2) * spacing
    tips = np.stack([position[0] + s, np.full(stops, position[1]), np.full(stops, height)], -1)
    rot = simulate.holder_rotation(np.full(stops, np.radians(tilt_deg)),
                                   np.full(stops, np.radians(-90.0)), np.zeros(stops))
    return rot, tips


def run(scene, renderer, geom, *, positions=POSITIONS, tilts=TILTS_DEG, stops=14,
        spacing=15.0, progress=None) -> Precision:
    """Render and track every stop; fit the lines. geom: ``pipeline.Geometry`` (table frame)."""
    shape = (len(tilts), len(positions), 3)
    out = {k: np.full(shape, np.nan) for k in ("fm", "fs", "tm", "ts")}
    tracked = np.zeros(shape[:2], int)
    jobs = [(a, p) for a in range(len(tilts)) for p in range(len(positions))]
    for a, p in (jobs if progress is None else progress(jobs)):
        rot, tips = track_poses(positions[p], tilts[a], stops=stops, spacing=spacing)
        truth = simulate.truth(scene, rot, tips)
        leds = []
        for k in range(stops):  # each stop from scratch: the scalpel was moved and set down
            left, right = renderer.pair(rot[k], tips[k])
            pose = pipeline.track_sequence(left[None], right[None], geom)
            leds.append(pose.leds[0])
        leds = np.asarray(leds)
        ok = np.all(np.isfinite(leds), axis=(1, 2))
        tracked[a, p] = int(ok.sum())
        if ok.sum() < 3:
            continue
        for light in range(3):
            d = line_distances(leds[ok, light])
            e = np.linalg.norm(leds[ok, light] - truth.leds[ok, light], axis=-1)
            out["fm"][a, p, light], out["fs"][a, p, light] = d.mean(), d.std(ddof=1)
            out["tm"][a, p, light], out["ts"][a, p, light] = e.mean(), e.std(ddof=1)
    return Precision(out["fm"], out["fs"], out["tm"], out["ts"], tracked)


def format_table(values_mm, paper_cm, title):
    """A Table 7.1/7.2 layout in cm: rows angle x light, columns P1..P9 and L.A. (light
    average), a last row P.A. (position average); each cell 'ours (paper)'."""
    n = values_mm.shape[1]
    lines = [title, "A  L  " + " ".join(f"{'P' + str(i + 1):>13}" for i in range(n))
             + f" {'L.A.':>13}"]
    cm = values_mm / 10.0
    for a in range(cm.shape[0]):
        for k, light in enumerate("RGB"):
            paper = paper_cm.get(a + 1, {}).get(light) if paper_cm else None
            cells = [f"{cm[a, i, k]:.3f} ({paper[i]:.3f})" if paper and i < len(paper)
                     else f"{cm[a, i, k]:.3f}        " for i in range(n)]
            pa = f" ({np.mean(paper):.3f})" if paper else "        "
            lines.append(f"{a + 1}  {light}  " + " ".join(f"{c:>13}" for c in cells)
                         + f" {np.nanmean(cm[a, :, k]):.3f}{pa}")
    lines.append("P.A.  " + " ".join(f"{np.nanmean(cm[:, i]):13.3f}" for i in range(n))
                 + f" {np.nanmean(cm):13.3f}")
    return "\n".join(lines)

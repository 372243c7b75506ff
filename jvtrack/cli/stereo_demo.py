"""``jvtrack stereo demo``: the whole chapter-7 system on the simulator, with its numbers.

An application on both the stereo pipeline (``jvtrack.stereo``) and the pose stream's record
(``jvtrack.server.schema`` writes trajectory.csv), hence beside the CLI rather than in the
pipeline. Steps: render a long-exposure pair and register the rig to the table (``table``);
render a pivot recording and calibrate the tip (``pivot``); render the tracing path over the arm
with three hidden-LED events (``simulate``); track it with ``pipeline.track_sequence`` (frames
in memory; pairs per second from the median of timed repeats after compilation); compare with
the truth; smooth (text's mean, Kalman) and measure each one's delay; write metrics.json,
trajectory.csv, table.json, pivot.json, two plots and a side-by-side video of every pair, and
the tracked inputs (left.mp4, right.mp4, stereo.json) for ``track_command``. mm throughout.
"""

from __future__ import annotations

import json
import shlex
import time
from pathlib import Path

import numpy as np

from jvtrack.server import schema
from jvtrack.stereo import (
    figures,
    pipeline,
    pivot,
    reasons,
    rig,
    simulate,
    smoothing,
    sources,
    table,
    track,
)

WRONG_TIP_MM = 2.0  # an ok pair whose tip is farther than this from the truth is wrong
FPS = 30.0  # the simulated cameras' pair rate
# the tracked frames: FFV1 (lossless) in MP4; mp4v, OpenCV's default for .mp4, is lossy and
# moves the LEDs' centers (see track_command)
INPUT_FOURCC = "FFV1"
INPUT_VIDEOS = ("left.mp4", "right.mp4")


def _rows(pose, t, smoothed):
    """traj.csv rows of a tracked sequence (``pipeline.track_sequence``'s poses)."""
    for i in range(len(t)):
        yield schema.pair_row(track.TrackedPair(i, t[i], pose.ok[i], pose.reason[i],
                                                pose.tip[i], pose.direction[i], pose.leds[i],
                                                smoothed[i]))


def _rms(x):
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x**2))) if x.size else float("nan")


def track_timed(lefts, rights, geom, *, repeats=3):
    """Track frames in memory (``pipeline.track_sequence``); returns (poses, seconds of the
    first call (compilation included), pairs per second: the median of ``repeats`` timed
    runs after it)."""
    t0 = time.perf_counter()
    pose = pipeline.track_sequence(lefts, rights, geom)
    first_s = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        pipeline.track_sequence(lefts, rights, geom)
        times.append(time.perf_counter() - t0)
    pps = len(lefts) / float(np.median(times))
    return pose, first_s, pps


def track_command(out, *, jvtrack="jvtrack") -> str:
    """The ``jvtrack stereo track`` command line that tracks the demo's inputs in ``out``
    (left.mp4, right.mp4, stereo.json, with its table.json and pivot.json) as the demo did and
    writes ``out``/tracked.csv: trajectory.csv again (``--smooth mean``: the demo's smoothing;
    ``--fps``: t = pair / fps, as the demo's t). The videos are FFV1, lossless, so the frames
    cv2.VideoCapture reads back are the frames the demo tracked; with lossy mp4v the
    compression moves the LEDs' centers and the tips by about as much as the tracker's own
    error (docs/decisions/34-stereo-demo-inputs.md)."""
    out = Path(out)
    args = [jvtrack, "stereo", "track", "--calib", out / "stereo.json", "--table",
            out / "table.json", "--pivot", out / "pivot.json", "--left", out / INPUT_VIDEOS[0],
            "--right", out / INPUT_VIDEOS[1], "--smooth", "mean", "--fps", f"{FPS:g}", "--out",
            out / "tracked.csv"]
    return " ".join(shlex.quote(str(a)) for a in args)


def run_demo(out, *, frames=240, seed=0, log=print, progress=None) -> dict:
    """Run the simulated system and write its outputs into ``out``; returns the metrics."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    scene = simulate.default_scene()
    renderer = simulate.Renderer(scene, seed=seed)
    fps = FPS
    (out / "stereo.json").write_text(json.dumps(rig.rig_to_dict(scene.rig), indent=2) + "\n")

    reg_l, reg_r = renderer.registration_pair()
    reg = table.register(scene.rig, reg_l, reg_r, layout=scene.layout)
    table.save(out / "table.json", reg, layout=scene.layout)
    true_m = np.eye(4)
    r_l, t_l = scene.poses[0]
    true_m[:3, :3], true_m[:3, 3] = r_l.T, -r_l.T @ t_l
    reg_err = np.linalg.norm(table.apply(reg.T_table_left, [0.0, 0.0, 0.0])
                             - true_m[:3, 3])
    log(f"registration: {reg.left.rms:.3f} / {reg.right.rms:.3f} px rms, left camera center "
        f"{reg_err:.2f} mm from the truth")

    prot, ptip = simulate.pivot_path(n=min(90, frames))
    pl, pr = renderer.sequence(prot, ptip, progress=progress)
    geom0 = pipeline.make_geometry(scene.rig, T_table_left=reg.T_table_left)
    # the LEDs as triangulated (pivot.calibrate's docstring says why)
    ppose = pipeline.track_sequence(pl, pr, geom0,
                                    config=pipeline.PipelineConfig(rigid_fit=False))
    del pl, pr
    cal = pivot.calibrate(ppose.leds, ppose.ok)
    pivot.save(out / "pivot.json", cal)
    d_true = scene.holder.tip_offset
    log(f"pivot: D = {float(cal.tip_holder[2]):.3f} mm (true {d_true}), rms "
        f"{float(cal.rms):.3f} mm over {int(cal.used)} pairs")

    rot, tip, t = simulate.tracing_path(n=frames, fps=fps)
    hidden = simulate.default_hidden(frames)
    truth = simulate.truth(scene, rot, tip, hidden=hidden)
    lefts, rights = renderer.sequence(rot, tip, hidden, progress=progress)
    for name, video in zip(INPUT_VIDEOS, (lefts, rights)):
        sources.write_video(out / name, video, fps=fps, fourcc=INPUT_FOURCC)
    geom = pipeline.make_geometry(scene.rig, T_table_left=reg.T_table_left,
                                  tip_holder=np.asarray(cal.tip_holder))
    pose, compile_s, pps = track_timed(lefts, rights, geom)

    ok = pose.ok
    hidden_any = hidden.any(axis=(1, 2))
    tip_err = np.linalg.norm(pose.tip - truth.tip, axis=-1)
    led_err = np.linalg.norm(pose.leds - truth.leds, axis=-1)
    wrong = ok & (tip_err > WRONG_TIP_MM)
    tips32 = np.nan_to_num(pose.tip).astype(np.float32)
    mean_tip = np.asarray(smoothing.moving_mean(tips32, ok))
    kal_tip = np.asarray(smoothing.kalman(tips32, ok, smoothing.kalman_params(dt=1 / fps)))
    reason_counts = {reasons.name(c): int(np.sum(pose.reason == c))
                     for c in np.unique(pose.reason)}
    metrics = {
        "units": "mm",
        "frames": int(frames),
        "tracked_fraction": float(np.mean(ok[~hidden_any])),
        "tracked_fraction_all": float(np.mean(ok)),
        "tip_rmse_mm": _rms(tip_err[ok]),
        "led_rmse_mm": _rms(led_err[ok].ravel()),
        "tip_max_error_mm": float(np.nanmax(tip_err[ok])) if ok.any() else None,
        "pairs_per_second": pps,
        "first_call_seconds": compile_s,
        "acquisitions": int(np.sum(pose.acquired)),
        "hidden_led_frames": int(hidden_any.sum()),
        "hidden_failed": int(np.sum(hidden_any & ~ok)),
        "hidden_recovered": int(np.sum(hidden_any & ok & ~wrong)),
        "wrong_tip_ok_frames": int(np.sum(wrong)),
        "reasons": reason_counts,
        "registration_rms_px": [reg.left.rms, reg.right.rms],
        "registration_camera_error_mm": float(reg_err),
        "registration_stereo_check": {"rotation_deg": reg.stereo_rotation_deg,
                                      "translation_mm": reg.stereo_translation},
        "pivot_tip_offset_mm": float(cal.tip_holder[2]),
        "pivot_true_tip_offset_mm": d_true,
        "pivot_rms_mm": float(cal.rms),
        "smoothing": {
            "mean_n": smoothing.TEXT_N,
            "mean_delay_frames": smoothing.delay(mean_tip, truth.tip),
            "kalman_delay_frames": smoothing.delay(kal_tip, truth.tip),
            "mean_tip_rmse_mm": _rms(np.linalg.norm(mean_tip - truth.tip, axis=-1)),
            "kalman_tip_rmse_mm": _rms(np.linalg.norm(kal_tip - truth.tip, axis=-1)),
            "frame_ms": 1000.0 / fps,
        },
    }
    schema.write_trajectory(out / "trajectory.csv", _rows(pose, t, mean_tip))
    figures.plot_tip_path(out / "tip_path.png", pose.tip, truth.tip, ok, smoothed=mean_tip,
                         label=f"mean of {smoothing.TEXT_N + 1}")
    figures.plot_errors(out / "errors.png", tip_err, led_err, ok, hidden_any)
    figures.write_pairs_video(out / "stereo.mp4", lefts, rights, pose.uv, ok, truth_uv=truth.uv,
                              fps=fps)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    return metrics

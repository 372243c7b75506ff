"""Tables 7.1 and 7.2 (dissertation 7.4.3) reproduced in simulation, beside the paper's; and
the tip and LED errors per scene beside OpenCV's plain pipeline.

    python benchmarks/stereo_precision.py [--spacing 15] [--stops 14]
    python benchmarks/stereo_precision.py --scenes [--pairs 60] [--registration subpix edges]
                                          [--triangulated]

Nine straight tracks over the table (a 3 x 3 grid of centers, 100 mm apart), two tilts of the
holder (40 and 10 degrees from vertical), 14 stops 15 mm apart on each track (the text's 20 cm
interval cannot fit 14 stops on the table), one stereo pair per stop rendered by the simulator
(mm) and tracked from scratch with the registered default rig. Printed in cm like the paper:
the mean absolute and the standard deviation of the distances to the line fitted to each
light's points, each cell "simulation (paper)", then the same for the true error that only a
simulation knows.

``--scenes``: the tracing path (every 240 / ``--pairs``-th pair of the demo's, no hidden LEDs)
in scenes that vary one thing from the default: the rig 50 % farther from the table, the
holder tilted 25 degrees more, twice the lens blur, three times the sensor noise. Each scene
registers its own rig to the table (its registration pair) and tracks with the true D; printed
per scene: the tip and LED RMS errors (tracked pairs), the fraction tracked and the wrong tips
reported ok (off by more than the demo's WRONG_TIP_MM), for jvtrack and for the plain numpy +
cv2 pipeline of issue 32 (benchmarks/stereo_vs_opencv.py's OpenCVTracker on the whole frame,
centers weighted by the value above the threshold: center floor = threshold), in one run.
``--registration``: the fiducial corners the registration uses (``table.register``'s
corner_refinement: "edges", the default, or "subpix", cv2's corners as before record 50); with
both, each scene's same frames are tracked with either registration, and the registration's
own error is printed too: the LED positions of the path's truth taken to the left camera and
back through the registered transform (the error it alone adds to the LEDs, mm), the angle
and the camera center's offset of the registered transform against the true one.
``--triangulated``: jvtrack's LEDs also as triangulated, without the rigid fit of the learned
triangle (``PipelineConfig(rigid_fit=False)``), on the same frames: the "tip tri." and
"LED tri." columns.
"""
import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from jvtrack.cli.stereo_demo import WRONG_TIP_MM
from jvtrack.stereo import pipeline, precision, simulate, table

sys.path.insert(0, str(Path(__file__).resolve().parent))
import run_record  # noqa: E402
import stereo_vs_opencv  # noqa: E402


def farther(scene, factor):
    """The scene with both cameras moved back along the left camera's optical axis, so that
    the table is ``factor`` times as far (the stereo calibration unchanged)."""
    (r_l, t_l), _ = scene.poses
    t_l = t_l + np.array([0.0, 0.0, (factor - 1.0) * t_l[2]])
    right = (scene.rig.R @ r_l, scene.rig.R @ t_l + scene.rig.T)
    return dataclasses.replace(scene, poses=((r_l, t_l), right))


def scenes():
    """{name: (scene, extra holder tilt in degrees)}."""
    base = simulate.default_scene()
    render = base.render
    return {
        "default": (base, 0.0),
        "far (x1.5)": (farther(base, 1.5), 0.0),
        "tilted (+25 deg)": (base, 25.0),
        "blurred (psf x2)": (dataclasses.replace(
            base, render=dataclasses.replace(render, psf_sigma=2 * render.psf_sigma)), 0.0),
        "noisy (x3)": (dataclasses.replace(base, render=dataclasses.replace(
            render, read_noise=3 * render.read_noise, shot_noise=9 * render.shot_noise)), 0.0),
    }


def tilted_path(pairs, extra_tilt_deg):
    """Every (240 // pairs)-th pose of the 240-pair tracing path, the holder tilted
    ``extra_tilt_deg`` more."""
    rot, tips, _ = simulate.tracing_path(n=240, extra_tilt_deg=extra_tilt_deg)
    idx = np.arange(0, 240, max(240 // pairs, 1))[:pairs]
    return rot[idx], tips[idx]


def _errors(ok, tip, leds, truth):
    tip_err = np.linalg.norm(tip - truth.tip, axis=-1)
    led_err = np.linalg.norm(leds - truth.leds, axis=-1)
    rms = (lambda e: float(np.sqrt(np.mean(e**2))) if e.size else float("nan"))
    return {"tip_rmse_mm": rms(tip_err[ok]), "led_rmse_mm": rms(led_err[ok].ravel()),
            "tracked": float(np.mean(ok)), "wrong_tip_ok": int(np.sum(ok & (tip_err >
                                                                            WRONG_TIP_MM)))}


def registration_error(scene, reg, truth):
    """What the registration alone adds: the true LEDs (T, 3, 3) taken to the left camera
    and back through reg.T_table_left (RMS mm), and the transform's rotation error (degrees)
    and camera-center error (mm) against the simulator's pose."""
    r, t = scene.poses[0]
    leds = truth.leds.reshape(-1, 3)
    led = np.linalg.norm(table.apply(reg.T_table_left, leds @ r.T + t) - leds, axis=-1)
    m = reg.T_table_left
    return {"led_rmse_mm": float(np.sqrt(np.mean(led**2))),
            "rotation_deg": table.rotation_angle_deg(m[:3, :3], r.T),
            "center_mm": float(np.linalg.norm(m[:3, 3] + r.T @ t))}


def run_scenes(pairs, seed, registrations=("edges",), triangulated=False):
    """Track every scene with jvtrack and OpenCV's plain pipeline, registered each way in
    ``registrations`` (the same frames), and with ``triangulated`` jvtrack without the rigid
    fit too; returns {registration: {scene: {..}}}."""
    out = {k: {} for k in registrations}
    for name, (scene, extra_tilt) in tqdm(scenes().items(), desc="scenes", file=sys.stderr):
        renderer = simulate.Renderer(scene, seed=seed)
        reg_pair = renderer.registration_pair()
        rot, tips = tilted_path(pairs, extra_tilt)
        truth = simulate.truth(scene, rot, tips)
        lefts, rights = renderer.sequence(rot, tips)
        d = scene.holder.tip_offset
        for how in registrations:
            reg = table.register(scene.rig, *reg_pair, layout=scene.layout,
                                 corner_refinement=how)
            geom = pipeline.make_geometry(scene.rig, T_table_left=reg.T_table_left,
                                          tip_offset=d)
            pose = pipeline.track_sequence(lefts, rights, geom)
            plain = stereo_vs_opencv.OpenCVTracker(scene.rig, reg.T_table_left, d,
                                                   windows=False,
                                                   center_floor=stereo_vs_opencv.THRESH)
            res = [plain(lefts[i], rights[i]) for i in range(len(tips))]
            ok = np.array([r is not None for r in res])
            nan3 = np.full(3, np.nan)
            cv_tip = np.array([nan3 if r is None else r[1] for r in res])
            cv_leds = np.array([np.full((3, 3), np.nan) if r is None else r[0] for r in res])
            out[how][name] = {"jvtrack": _errors(pose.ok, pose.tip, pose.leds, truth),
                              "opencv_plain": _errors(ok, cv_tip, cv_leds, truth),
                              "registration": registration_error(scene, reg, truth)}
            if triangulated:
                raw = pipeline.track_sequence(lefts, rights, geom,
                                              config=pipeline.PipelineConfig(rigid_fit=False))
                out[how][name]["jvtrack_triangulated"] = _errors(raw.ok, raw.tip, raw.leds,
                                                                 truth)
    return out


def print_scenes(results, pairs):
    print(f"{pairs} pairs per scene (tracing path, true D, registered rig); errors over "
          "tracked pairs, mm; reg.: the registration's own LED error, rotation (deg) and "
          "camera center (mm) errors")
    print(f"{'registration':<12} {'scene':<18} {'tip jvtrack':>11} {'tip plain':>10} "
          f"{'LED jvtrack':>11} {'LED plain':>10} {'tracked':>15} {'wrong ok':>9} "
          f"{'reg. LED':>8} {'reg. rot':>8} {'reg. ctr':>8} {'tip tri.':>8} {'LED tri.':>8}")
    for how, per_scene in results.items():
        for name, r in per_scene.items():
            j, c, g = r["jvtrack"], r["opencv_plain"], r["registration"]
            tri = r.get("jvtrack_triangulated", {})
            tri_tip, tri_led = (tri.get(k, float("nan")) for k in ("tip_rmse_mm", "led_rmse_mm"))
            print(f"{how:<12} {name:<18} {j['tip_rmse_mm']:11.3f} {c['tip_rmse_mm']:10.3f} "
                  f"{j['led_rmse_mm']:11.3f} {c['led_rmse_mm']:10.3f} "
                  f"{j['tracked']:7.3f}/{c['tracked']:.3f} "
                  f"{j['wrong_tip_ok']:4d}/{c['wrong_tip_ok']:<4d} "
                  f"{g['led_rmse_mm']:8.3f} {g['rotation_deg']:8.4f} {g['center_mm']:8.3f} "
                  f"{tri_tip:8.3f} {tri_led:8.3f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spacing", type=float, default=15.0, help="mm between stops (15)")
    ap.add_argument("--stops", type=int, default=14)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", metavar="FILE", help="also write the overall numbers and the run")
    ap.add_argument("--scenes", action="store_true",
                    help="the errors per scene beside OpenCV's plain pipeline instead")
    ap.add_argument("--pairs", type=int, default=60, help="pairs per scene (--scenes)")
    ap.add_argument("--registration", nargs="+", choices=table.CORNER_REFINEMENTS,
                    default=["edges"], help="fiducial corners of the registration (--scenes; "
                    "edges, the default, or subpix: cv2's alone; both: side by side)")
    ap.add_argument("--triangulated", action="store_true",
                    help="also jvtrack's LEDs without the rigid fit (--scenes; same frames)")
    args = ap.parse_args()
    run = run_record.start()
    t0 = time.perf_counter()
    if args.scenes:
        results = run_scenes(args.pairs, args.seed, args.registration, args.triangulated)
        print_scenes(results, args.pairs)
        print(f"({time.perf_counter() - t0:.0f} s)")
        if args.json:
            run_record.write(args.json, run, {"pairs": args.pairs, "registrations": results})
        return
    scene = simulate.default_scene()
    renderer = simulate.Renderer(scene, seed=args.seed)
    reg = table.register(scene.rig, *renderer.registration_pair(), layout=scene.layout)
    geom = pipeline.make_geometry(scene.rig, T_table_left=reg.T_table_left,
                                  tip_offset=scene.holder.tip_offset)
    res = precision.run(scene, renderer, geom, stops=args.stops, spacing=args.spacing,
                        progress=lambda jobs: tqdm(jobs, desc="tracks", file=sys.stderr))
    print(f"{args.stops} stops {args.spacing:g} mm apart per track; tilts "
          f"{precision.TILTS_DEG} deg; stops tracked: {int(res.tracked.sum())} of "
          f"{res.tracked.size * args.stops}")
    print()
    print(precision.format_table(res.fit_mean, precision.PAPER_TABLE_7_1_CM,
                                 "Table 7.1: mean absolute distance to the fitted line, cm, "
                                 "simulation (paper)"))
    print()
    print(precision.format_table(res.fit_std, precision.PAPER_TABLE_7_2_CM,
                                 "Table 7.2: standard deviation of the distances, cm, "
                                 "simulation (paper)"))
    print()
    print(precision.format_table(res.true_mean, None, "True error: mean |measured - true|, cm"))
    print()
    print(precision.format_table(res.true_std, None, "True error: standard deviation, cm"))
    print()
    print(f"overall: line-fit mean {np.nanmean(res.fit_mean) / 10:.4f} cm, std "
          f"{np.nanmean(res.fit_std) / 10:.4f} cm (paper {precision.PAPER_OVERALL_CM['mean']}, "
          f"{precision.PAPER_OVERALL_CM['std']}); true error mean "
          f"{np.nanmean(res.true_mean) / 10:.4f} cm, std {np.nanmean(res.true_std) / 10:.4f} cm")
    print(f"({time.perf_counter() - t0:.0f} s)")
    if args.json:
        run_record.write(args.json, run, {
            "stops": args.stops, "spacing_mm": args.spacing, "paper_cm": precision.PAPER_OVERALL_CM,
            "fit_mean_cm": float(np.nanmean(res.fit_mean) / 10),
            "fit_std_cm": float(np.nanmean(res.fit_std) / 10),
            "true_mean_cm": float(np.nanmean(res.true_mean) / 10),
            "true_std_cm": float(np.nanmean(res.true_std) / 10)})


if __name__ == "__main__":
    main()

"""The LED centers' weight floor theta_C (``PipelineParams.center_floor``) swept in simulation.

    python benchmarks/stereo_center_floor.py [--floors 0 50 60 70 100] [--seed 1]

The simulator's pivot recording (90 pairs, not the demo's tracing path, which the choice is
then checked on), tracked with weights max(v - theta_C, 0) for each floor, once with the
registered rig and once with the true table transform (which separates the centers' error
from the registration's). Printed per floor: the tip and LED RMS errors (mm), the RMS error of
the LED centers in the images (px) and the fraction tracked.
"""
import argparse
import sys
from pathlib import Path

import numpy as np

from jvtrack.stereo import pipeline, simulate, table

sys.path.insert(0, str(Path(__file__).resolve().parent))
import run_record  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--floors", type=float, nargs="+", default=[0.0, 50.0, 60.0, 70.0, 100.0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", metavar="FILE", help="also write the numbers and the run here")
    args = ap.parse_args()
    run = run_record.start()
    scene = simulate.default_scene()
    renderer = simulate.Renderer(scene, seed=args.seed)
    reg = table.register(scene.rig, *renderer.registration_pair(), layout=scene.layout)
    rot, tips = simulate.pivot_path(n=90)
    truth = simulate.truth(scene, rot, tips)
    lefts, rights = renderer.sequence(rot, tips)
    r_l, t_l = scene.poses[0]
    true_m = np.eye(4)
    true_m[:3, :3], true_m[:3, 3] = r_l.T, -r_l.T @ t_l
    results = {}
    print(f"{'table':<11} {'floor DN':>8} {'tip mm':>7} {'LED mm':>7} {'center px':>9} "
          f"{'tracked':>7}")
    for label, m in (("registered", reg.T_table_left), ("true", true_m)):
        geom = pipeline.make_geometry(scene.rig, T_table_left=m,
                                      tip_offset=scene.holder.tip_offset)
        for floor in args.floors:
            pose = pipeline.track_sequence(lefts, rights, geom,
                                           params=pipeline.default_params(center_floor=floor))
            ok = pose.ok
            rms = (lambda e: float(np.sqrt(np.mean(e**2))))
            row = {"tip_rmse_mm": rms(np.linalg.norm(pose.tip - truth.tip, axis=-1)[ok]),
                   "led_rmse_mm": rms(np.linalg.norm(pose.leds - truth.leds, axis=-1)[ok]),
                   "center_rmse_px": rms(np.linalg.norm(pose.uv - truth.uv, axis=-1)[ok]),
                   "tracked": float(ok.mean())}
            results[f"{label} {floor:g}"] = row
            print(f"{label:<11} {floor:8.0f} {row['tip_rmse_mm']:7.3f} {row['led_rmse_mm']:7.3f} "
                  f"{row['center_rmse_px']:9.4f} {row['tracked']:7.3f}", flush=True)
    if args.json:
        run_record.write(args.json, run, results)


if __name__ == "__main__":
    main()

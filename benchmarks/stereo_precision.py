"""Tables 7.1 and 7.2 (dissertation 7.4.3) reproduced in simulation, beside the paper's.

    python benchmarks/stereo_precision.py [--spacing 15] [--stops 14]

Nine straight tracks over the table (a 3 x 3 grid of centers, 100 mm apart), two tilts of the
holder (40 and 10 degrees from vertical), 14 stops 15 mm apart on each track (the text's 20 cm
interval cannot fit 14 stops on the table), one stereo pair per stop rendered by the simulator
(mm) and tracked from scratch with the registered default rig. Printed in cm like the paper:
the mean absolute and the standard deviation of the distances to the line fitted to each
light's points, each cell "simulation (paper)", then the same for the true error that only a
simulation knows.
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from jvtrack.stereo import pipeline, precision, simulate, table

sys.path.insert(0, str(Path(__file__).resolve().parent))
import run_record  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spacing", type=float, default=15.0, help="mm between stops (15)")
    ap.add_argument("--stops", type=int, default=14)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", metavar="FILE", help="also write the overall numbers and the run")
    args = ap.parse_args()
    run = run_record.start()
    t0 = time.perf_counter()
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

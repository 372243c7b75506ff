"""Track-ability at initialization (sections 4.3, 5.2.1) beside the dissertation's Table 5.1.

    python benchmarks/trackability.py [--sequences DIR...] [--methods color vote] [--json FILE]

Prints, per sequence, each method's first-frame score and verdict (TRACKABLE above 0.5, MAY BE
TRACKED above 0.2) and the score Table 5.1 lists for it, where it does (OTB50 sequences; the
dissertation's sequences are the full OTB ones, whose first frame and box ours share).
``--json FILE`` writes the scores, verdicts and Table 5.1's scores with the run's context
(``run_record``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from jvtrack import api, sequences, shared_data
from jvtrack.trackers import METHODS

sys.path.insert(0, str(Path(__file__).resolve().parent))
import run_record  # noqa: E402

# Table 5.1 of the dissertation: track-ability of the target with the color descriptor (OTB50)
TABLE_5_1 = {
    "Basketball": 0.301,
    "Bolt": 0.223,
    "Boy": 0.533,
    "CarDark": 0.078,
    "CarScale": 0.382,
    "Coke": 0.243,
    "Couple": 0.248,
    "Crossing": 0.407,
    "David": 0.357,
    "David3": 0.368,
    "Deer": 0.189,
    "Doll": 0.541,
    "FaceOcc1": 0.422,
    "Football1": 0.143,
    "Girl": 0.463,
    "Ironman": 0.123,
    "Jogging": 0.443,
    "Jogging1": 0.440,
    "Lemming": 0.447,
    "Liquor": 0.520,
    "Matrix": 0.323,
    "MotorRolling": 0.237,
    "MountainBike": 0.318,
    "Shaking": 0.070,
    "Singer1": 0.558,
    "Singer2": 0.027,
    "Skating1": 0.263,
    "Skiing": 0.455,
    "Soccer": 0.128,
    "Subway": 0.327,
    "Tiger1": 0.403,
    "Tiger2": 0.544,
    "Trellis": 0.302,
    "Walking": 0.526,
    "Walking2": 0.425,
    "Woman": 0.514,
}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sequences", nargs="+", metavar="DIR",
                        help="sequence folders (default: the shared data's tracking/)")
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    parser.add_argument("--json", metavar="FILE", help="also write the scores and the run here")
    args = parser.parse_args(argv)
    run = run_record.start()

    folders = args.sequences or [str(shared_data.path("tracking"))]
    seqs = sequences.find_sequences(folders)
    print("| sequence | " + " | ".join(args.methods) + " | Table 5.1 |")
    print("|---|" + "---|" * len(args.methods) + "---|")
    rows = {}
    for seq in seqs:
        first = next(sequences.iter_frames(seq))
        checks = {m: api.trackability(first, seq.boxes[0], method=m) for m in args.methods}
        rows[seq.name] = {m: c._asdict() for m, c in checks.items()}
        listed = TABLE_5_1.get(seq.name)
        rows[seq.name]["table_5_1"] = listed
        print(
            f"| {seq.name} | "
            + " | ".join(f"{c.score:.3f} ({c.verdict})" for c in checks.values())
            + f" | {'-' if listed is None else f'{listed:.3f}'} |"
        )
    if args.json:
        run_record.write(args.json, run, {"methods": list(args.methods), "sequences": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())

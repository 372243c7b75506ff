"""The first call of the track-ability check: jitted (what ``jvtrack.api.trackability`` runs) beside
the same check op by op, each in a fresh process.

    python benchmarks/trackability_first_call.py [--sequence tracking/Crossing] [--repeats 2]

For each method and each way, a fresh Python process loads the sequence's first frame (and the
method's weights), then times one call of the check, compilation included; the two ways of a
method run one after the other, ``--repeats`` times alternating, and the script prints each
time and the ratio op by op / jitted of the medians. The scores of the two ways agree to float32
rounding (printed).
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys

from jvtrack.trackers import METHODS

CHILD = r"""
import json, sys, time
import jax, jax.numpy as jnp, numpy as np
from jvtrack import sequences, shared_data
from jvtrack.trackers import driver, get_tracker
method, mode, part = sys.argv[1:4]
seq = sequences.load_sequence(shared_data.path(*part.split("/")))
frame = sequences.load_frames(seq)[0]
box = jnp.asarray(np.asarray(seq.boxes[0], np.float32))
hw = jnp.asarray(frame.shape[:2], jnp.int32)
tracker = get_tracker(method)
options = dict(config=tracker.default_config, params=tracker.default_params(),
               weights=tracker.load_weights() if tracker.load_weights else None)
start = time.perf_counter()
if mode == "jitted":
    check = driver.check_trackability(tracker, frame, box, hw, **options)
else:
    check = tracker.trackability(frame, box, hw, **options)
score = float(check.score)
print(json.dumps({"seconds": time.perf_counter() - start, "score": score}))
"""


def first_call(method: str, mode: str, part: str) -> dict:
    done = subprocess.run([sys.executable, "-c", CHILD, method, mode, part], check=True,
                          capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sequence", default="tracking/Crossing",
                        help="part of the shared data, e.g. tracking/Crossing")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    args = parser.parse_args(argv)
    print(f"first call of the track-ability check on {args.sequence}'s first frame "
          "(fresh process each; seconds, compilation included)")
    for method in args.methods:
        times = {"op by op": [], "jitted": []}
        scores = {}
        for _ in range(args.repeats):
            for label, mode in (("op by op", "eager"), ("jitted", "jitted")):
                got = first_call(method, mode, args.sequence)
                times[label].append(got["seconds"])
                scores[label] = got["score"]
        eager, jitted = (statistics.median(times[k]) for k in ("op by op", "jitted"))
        print(f"{method:8s} op by op {' / '.join(f'{t:.2f}' for t in times['op by op'])} s, "
              f"jitted {' / '.join(f'{t:.2f}' for t in times['jitted'])} s: "
              f"op by op / jitted {eager / jitted:.2f}x; scores {scores['op by op']:.6f} / "
              f"{scores['jitted']:.6f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

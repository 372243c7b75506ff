"""Where bundle adjustment's time goes, on BAL ladybug-49-7776: each jitted piece timed alone.

    JAX_PLATFORMS=cpu python benchmarks/bundle_adjustment_profile.py [--problem F] [--repeats 3]

Prints wall-clock and CPU milliseconds per call (after a first, compiling call) of:
the cost; ``v -> J^T J v`` by ``jax.linearize`` + transpose of the residual function (the only
access to the Jacobian that jaxopt's LM gives its linear solver; the previous solver recovered
the 9x9 and 3x3 blocks from 12 of them and ran 2 per CG iteration); the per-observation
Jacobian blocks (``bundle._linearize``); the normal-equation blocks; one dense Schur step
(explicit S + Cholesky) and one PCG Schur step; and a tiny batched product (the S pair
contributions) as ``einsum`` against the unrolled multiply-add that ``schur.mat_mat`` uses.
"""
from __future__ import annotations

import argparse
import functools
import time
from pathlib import Path

import jax
import jax.numpy as jnp

from jvtrack.calibration import bundle, schur
from jvtrack.calibration.bal import load_bal

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
PROBLEM = DATA / "bal" / "ladybug_49_7776" / "problem-49-7776-pre.txt"


def timed(name, fn, *args, repeats):
    fn = jax.jit(fn)
    start = time.perf_counter()
    out = jax.block_until_ready(fn(*args))
    first = time.perf_counter() - start
    wall, cpu = time.perf_counter(), time.process_time()
    for _ in range(repeats):
        out = jax.block_until_ready(fn(*args))
    wall, cpu = (time.perf_counter() - wall) / repeats, (time.process_time() - cpu) / repeats
    print(f"{name:46s} {wall * 1e3:9.1f} {cpu * 1e3:9.1f} {first:9.2f}", flush=True)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problem", default=str(PROBLEM))
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    prob = load_bal(args.problem)
    c, p = len(prob.cameras), len(prob.points)
    print(f"{args.problem}: {c} cameras, {p} points, {len(prob.obs)} observations")
    print(f"{'piece':46s} {'wall ms':>9s} {'cpu ms':>9s} {'first s':>9s}")
    rep = dict(repeats=args.repeats)
    with jax.enable_x64(True):
        options = dict(loss="linear", f_scale=1.0, fixed_cameras=None, fixed_points=None,
                       maxiter=50, function_tolerance=1e-6, gradient_tolerance=1e-10,
                       parameter_tolerance=1e-8, linear_solver="dense", pcg_maxiter=50,
                       pcg_tolerance=0.0, pcg_eta=0.1)
        jargs, _ = bundle._arguments(*prob, **options)
        cams, pts, ci, pi, obs, weight, _, _, fs, lc, pairs, _ = jargs
        x = jnp.concatenate([cams.ravel(), pts.ravel()])
        data = (ci, pi, obs, weight, fs, lc)
        timed("cost 0.5 |r|^2", functools.partial(bundle._cost, num_cameras=c), x, *data, **rep)

        def residual(z):
            cameras, points = bundle._split(z, c)
            return bundle.bal_residuals(cameras, points, ci, pi, obs).reshape(-1)

        def jtj_v(z, v):
            _, lin = jax.linearize(residual, z)
            return jax.linear_transpose(lin, z)(lin(v))[0]

        timed("J^T J v, linearize + transpose (jaxopt's access)", jtj_v, x, jnp.ones_like(x),
              **rep)
        r, jc, jp = timed("Jacobian blocks (M,2,9), (M,2,3)",
                          functools.partial(bundle._linearize, num_cameras=c,
                                            run=schur.CAMERA_RUN), x, *data, **rep)
        blocks = timed("normal blocks U, V, g", functools.partial(
            schur.normal_blocks, num_cameras=c, num_points=p, run=schur.CAMERA_RUN), jc, jp, r,
            ci, pi, **rep)
        diag_c = jnp.diagonal(blocks.u, axis1=1, axis2=2) * 1e-3 + 1e-6
        diag_p = jnp.diagonal(blocks.v, axis1=1, axis2=2) * 1e-3 + 1e-6
        print(f"  ({len(pairs.first)} padded observation pairs)")
        timed("dense Schur step (S from pairs, Cholesky)", schur.dense_step, jc, jp, blocks,
              diag_c, diag_p, ci, pi, pairs, **rep)
        timed("PCG Schur step (eta 0.1, <= 500 iterations)",
              functools.partial(schur.pcg_step, maxiter=500, tol=0.0, eta=0.1,
                                run=schur.CAMERA_RUN), jc, jp, blocks, diag_c, diag_p, ci, pi,
              **rep)
        w = schur.mat_t_mat(jc, jp)
        a, b = w[pairs.first], jnp.swapaxes(w[pairs.second], -1, -2)
        timed("pair products 9x3 @ 3x9, einsum", lambda a, b: jnp.einsum("kij,kjl->kil", a, b),
              a, b, **rep)
        timed("pair products 9x3 @ 3x9, unrolled multiply-add", schur.mat_mat, a, b, **rep)


if __name__ == "__main__":
    main()

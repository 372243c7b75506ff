"""The damped normal equations of bundle adjustment, solved by eliminating the points (Schur).

Each observation m touches one camera ``c_m`` (9 parameters) and one point ``p_m`` (3): its
Jacobian is two blocks, ``jc[m]`` (2, 9) and ``jp[m]`` (2, 3). The normal matrix ``J^T J`` then
has camera blocks ``U_c = sum jc^T jc`` (9, 9), point blocks ``V_p = sum jp^T jp`` (3, 3) and
one coupling block ``W_m = jc[m]^T jp[m]`` (9, 3) per observation. The LM step solves

    [U + D_c   W    ] [dc]   [-g_c]
    [W^T     V + D_p] [dp] = [-g_p]

(``D`` the diagonal damping) by eliminating the points: the reduced camera system
``S dc = -g_c + W (V + D_p)^-1 g_p`` with ``S = U + D_c - W (V + D_p)^-1 W^T``, then
``dp = (V + D_p)^-1 (-g_p - W^T dc)``. Two ways to solve it (Ceres' DENSE_SCHUR and
ITERATIVE_SCHUR with SCHUR_JACOBI):

* ``dense_step``: S formed explicitly (9C, 9C) and factorized by Cholesky. S's block (c, c')
  gathers ``W_m V_p^-1 W_m'^T`` over pairs of observations m, m' of one point, so the pairs are
  listed on the host once per problem (``observation_pairs``, padded to a size bucket so that
  problems of similar size share one compiled solve). Exact; memory O(pairs + C^2).
* ``pcg_step``: S applied implicitly (two passes over the observations per product) inside
  preconditioned conjugate gradients, preconditioned by S's own diagonal camera blocks.
  Memory O(M + P + C): for problems whose S does not fit.

Everything is shaped by (C, P, M) and the pair count alone: one ``lax.while_loop`` for CG, no
loop unrolled over cameras or points, so the compile time does not grow with the problem.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jvtrack.calibration.bal import CAMERA_SIZE, POINT_SIZE

CAMERA_RUN = 16  # observations per camera run (``camera_runs``): <= C x 15 padding


# Tiny batched matrix products with the contracted axis (2, 3 or 9 long) summed in Python: XLA
# fuses the few multiply-adds into one elementwise loop with the output's shape. A batched
# dot_general of 3x3 or 9x3 blocks, or a broadcast product reduced by jnp.sum (which XLA
# materializes), runs several times slower on the CPU (benchmarks/bundle_adjustment_profile.py).
def _contract(terms):
    total = terms[0]
    for term in terms[1:]:
        total = total + term
    return total


def mat_mat(a, b):
    """(..., i, k) @ (..., k, j) -> (..., i, j)."""
    return _contract([a[..., :, k, None] * b[..., None, k, :] for k in range(a.shape[-1])])


def mat_t_mat(a, b):
    """(..., k, i)^T @ (..., k, j) -> (..., i, j)."""
    return _contract([a[..., k, :, None] * b[..., k, None, :] for k in range(a.shape[-2])])


def mat_vec(a, v):
    """(..., i, j) @ (..., j) -> (..., i)."""
    return _contract([a[..., :, k] * v[..., k, None] for k in range(a.shape[-1])])


def mat_t_vec(a, v):
    """(..., k, i)^T @ (..., k) -> (..., i)."""
    return _contract([a[..., k, :] * v[..., k, None] for k in range(a.shape[-2])])


def inv3(a):
    """Inverse of (..., 3, 3) matrices by the adjugate (elementwise; inf/nan when singular)."""
    def c(i, j):
        return a[..., i % 3, j % 3]
    cof = jnp.stack([jnp.stack([c(j + 1, i + 1) * c(j + 2, i + 2)
                                - c(j + 1, i + 2) * c(j + 2, i + 1) for j in range(3)], axis=-1)
                     for i in range(3)], axis=-2)
    det = jnp.sum(a[..., 0, :] * cof[..., :, 0], axis=-1)
    return cof / det[..., None, None]


class NormalBlocks(NamedTuple):
    """The blocks of ``J^T J`` and ``g = J^T r`` of one linearization."""

    u: jax.Array  # (C, 9, 9) camera blocks
    v: jax.Array  # (P, 3, 3) point blocks
    g_cameras: jax.Array  # (C, 9)
    g_points: jax.Array  # (P, 3)


class Pairs(NamedTuple):
    """Pairs (first <= second) of observations of one point, padded (``observation_pairs``)."""

    first: jax.Array  # (K,) int32 observation index
    second: jax.Array  # (K,) int32 observation index
    block: jax.Array  # (K,) int32 ``c_first * C + c_second``, the block of S the pair adds to
    weight: jax.Array  # (K,) float 1 (distinct), 0.5 (m with itself), 0 (padding)


def camera_runs(cam_idx, *, num_cameras, run=CAMERA_RUN):
    """Host-side (numpy) order of the observations in runs of ``run`` of one camera each.

    cam_idx: (M,) int. Returns (source (M',) int64, weight (M',) float): the observations
    sorted by camera, each camera's run padded to a multiple of ``run`` with weight-0 copies of
    its last observation, then weight-0 copies to ``M' = run * ceil((M + C (run - 1)) / run)``
    (so that M' depends on M and C alone, and problems of one size share a compiled solve).
    """
    cam_idx = np.asarray(cam_idx, np.int64)
    if cam_idx.size == 0:
        return np.zeros(0, np.int64), np.zeros(0)
    order = np.argsort(cam_idx, kind="stable")
    counts = np.bincount(cam_idx, minlength=num_cameras)
    lengths = -(-counts // run) * run
    slot_camera = np.repeat(np.arange(num_cameras), lengths)
    slot = np.arange(len(slot_camera)) - np.repeat(np.cumsum(lengths) - lengths, lengths)
    start = np.cumsum(counts) - counts  # each camera's first observation in ``order``
    source = order[start[slot_camera] + np.minimum(slot, counts[slot_camera] - 1)]
    weight = (slot < counts[slot_camera]).astype(np.float64)
    total = run * -(-(len(cam_idx) + num_cameras * (run - 1)) // run)
    fill = total - len(source)
    return (np.concatenate([source, np.full(fill, source[-1])]),
            np.concatenate([weight, np.zeros(fill)]))


def camera_apply(jc, x, cam_idx, *, run):
    """``jc_m x_{c_m}`` for every observation: (M, k) from jc (M, k, 9) and x (C, 9).

    With ``run > 1`` (observations in camera runs, ``camera_runs``) each run's camera vector is
    broadcast over the run: XLA:CPU's gather of a 9-wide row per observation costs about as much
    as the products themselves (decision record: "Bundle adjustment's CG product: camera
    vectors broadcast over their runs, not gathered").
    """
    if run == 1:
        return mat_vec(jc, x[cam_idx])
    per_run = jc.reshape(-1, run, *jc.shape[1:])
    x_run = x[cam_idx[::run]][:, None, None, :]
    return _contract([per_run[..., i] * x_run[..., i] for i in range(jc.shape[-1])]).reshape(
        jc.shape[:2])


def camera_rows(x, cam_idx, *, run):
    """``x[cam_idx]`` (M, ...) for per-camera rows x (C, ...); with ``run > 1`` (camera runs)
    gathered once per run and broadcast over it (``camera_apply``)."""
    if run == 1:
        return x[cam_idx]
    per_run = x[cam_idx[::run]][:, None]
    return jnp.broadcast_to(per_run, (per_run.shape[0], run) + x.shape[1:]).reshape(
        cam_idx.shape + x.shape[1:])


def camera_transpose_sum(jc, z, cam_idx, *, num_cameras, run):
    """``sum_m jc_m^T z_m`` over each camera's observations: (C, 9) from jc (M, k, 9), z (M, k).

    With ``run > 1`` each run is one (k run, 9)^T (k run) matrix-vector product, and only the
    runs are scattered to their cameras.
    """
    if run == 1:
        return _runs_to_cameras(mat_t_vec(jc, z), cam_idx, num_cameras, run)
    runs = jc.shape[0] // run
    per_run = jnp.einsum("rk,rki->ri", z.reshape(runs, -1), jc.reshape(runs, -1, jc.shape[-1]))
    return _runs_to_cameras(per_run, cam_idx, num_cameras, run)


def _runs_to_cameras(per_run, cam_idx, num_cameras, run):
    """Scatter-add of one value per camera run (sorted by camera when ``run > 1``)."""
    return jax.ops.segment_sum(per_run, cam_idx[::run], num_segments=num_cameras,
                               indices_are_sorted=run > 1)


def camera_gram(a, b, cam_idx, *, num_cameras, run):
    """``sum_m a_m^T b_m`` over each camera's observations: (C, n, n').

    a: (M, k, n), b: (M, k, n'); cam_idx: (M,) int. With ``run > 1`` the observations come in
    runs of ``run`` of one camera (``camera_runs``; M a multiple of ``run``): each run is one
    (k run, n)^T (k run, n') matrix product (XLA's GEMM, several times faster on the CPU than
    the per-observation 9x9 products and their scatter), and the runs are summed per camera.
    """
    count, k, n = a.shape
    runs = count // run
    products = jnp.einsum("rki,rkj->rij", a.reshape(runs, run * k, n),
                          b.reshape(runs, run * k, b.shape[-1]))
    return _runs_to_cameras(products, cam_idx, num_cameras, run)


def normal_blocks(jc, jp, r, cam_idx, pt_idx, *, num_cameras, num_points,
                  run=1) -> NormalBlocks:
    """``U``, ``V`` and the gradient from per-observation Jacobian blocks.

    jc: (M, 2, 9), jp: (M, 2, 3) Jacobian blocks; r: (M, 2) residuals; cam_idx, pt_idx: (M,)
    int; run: the observations' camera runs (``camera_gram``; 1 for any order). One
    ``segment_sum`` per kind of block: the camera sums (U and g_c) side by side, then the
    point sums (V and g_p) side by side (each scatter costs XLA:CPU compile time).
    """
    per_camera = camera_gram(jc, jnp.concatenate([jc, r[:, :, None]], axis=-1), cam_idx,
                             num_cameras=num_cameras, run=run)  # [U | g_c] (C, 9, 10)
    per_point = jax.ops.segment_sum(
        jnp.concatenate([mat_t_mat(jp, jp), mat_t_vec(jp, r)[..., None]], axis=-1), pt_idx,
        num_segments=num_points)  # [V | g_p] (P, 3, 4)
    n = jc.shape[-1]
    return NormalBlocks(u=per_camera[..., :n], v=per_point[..., :POINT_SIZE],
                        g_cameras=per_camera[..., n], g_points=per_point[..., POINT_SIZE])


def pair_count_bucket(count):
    """The padded length of ``count`` pairs: rounded up to 1/8 of its power of two (<= 12.5%
    padding), so that problems of similar structure share a compiled dense solve."""
    if count <= 64:
        return 64
    step = 2 ** (int(np.log2(count)) - 3)
    return int(-(-count // step) * step)


def observation_pairs(cam_idx, pt_idx, *, num_cameras, num_points) -> Pairs:
    """Host-side (numpy) list of the pairs ``m <= m'`` of observations of the same point.

    cam_idx, pt_idx: (M,) int. Returns ``Pairs`` of numpy arrays padded to
    ``pair_count_bucket`` with weight-0 entries (observation 0 with itself).
    """
    cam_idx, pt_idx = np.asarray(cam_idx, np.int64), np.asarray(pt_idx, np.int64)
    order = np.argsort(pt_idx, kind="stable")  # observations grouped by point
    counts = np.bincount(pt_idx, minlength=num_points)
    run_end = np.cumsum(counts)[pt_idx[order]]  # end of each sorted observation's point run
    partners = run_end - np.arange(len(order))  # itself and every later one of its point
    owner = np.repeat(np.arange(len(order)), partners)
    run_start = np.repeat(np.cumsum(partners) - partners, partners)
    offset = np.arange(len(owner)) - run_start
    first, second = order[owner], order[owner + offset]
    weight = np.where(offset == 0, 0.5, 1.0)
    padded = pair_count_bucket(len(first))
    pad = padded - len(first)
    first = np.concatenate([first, np.zeros(pad, np.int64)])
    second = np.concatenate([second, np.zeros(pad, np.int64)])
    weight = np.concatenate([weight, np.zeros(pad)])
    block = cam_idx[first] * num_cameras + cam_idx[second]
    by_block = np.argsort(block, kind="stable")  # sorted scatter indices
    first, second, block, weight = (a[by_block] for a in (first, second, block, weight))
    return Pairs(first.astype(np.int32), second.astype(np.int32), block.astype(np.int32),
                 weight)


def _damped(blocks, diag_c, diag_p):
    eye_c = jnp.eye(CAMERA_SIZE, dtype=blocks.u.dtype)
    eye_p = jnp.eye(POINT_SIZE, dtype=blocks.u.dtype)
    return blocks.u + diag_c[:, :, None] * eye_c, blocks.v + diag_p[:, :, None] * eye_p


def _reduced_rhs(jc, jp, blocks, v_inv, cam_idx, pt_idx, num_cameras, run):
    """``-g_c + W (V + D_p)^-1 g_p`` (C, 9) and ``(V + D_p)^-1 g_p`` (P, 3)."""
    vg = mat_vec(v_inv, blocks.g_points)
    w_vg = camera_transpose_sum(jc, mat_vec(jp, vg[pt_idx]), cam_idx, num_cameras=num_cameras,
                                run=run)
    return -blocks.g_cameras + w_vg, vg


def _back_substitute(jc, jp, blocks, v_inv, vg, dc, cam_idx, pt_idx, num_points, run):
    """``dp = (V + D_p)^-1 (-g_p - W^T dc)`` (P, 3)."""
    wt_dc = mat_t_vec(jp, camera_apply(jc, dc, cam_idx, run=run))
    wt_dc = jax.ops.segment_sum(wt_dc, pt_idx, num_segments=num_points)
    return -vg - mat_vec(v_inv, wt_dc)


def dense_step(jc, jp, blocks, diag_c, diag_p, cam_idx, pt_idx, pairs, *, run=1):
    """Exact damped step by the explicit reduced camera system and its Cholesky factor.

    jc, jp: (M, 2, 9), (M, 2, 3); blocks: ``NormalBlocks``; diag_c (C, 9), diag_p (P, 3): the
    damping added to the diagonal; pairs: ``Pairs`` of the problem; run as ``normal_blocks``.
    Returns (dc (C, 9), dp (P, 3)); non-finite when S is not positive definite (LM then rejects
    the step).
    """
    num_cameras, num_points = blocks.u.shape[0], blocks.v.shape[0]
    u, v = _damped(blocks, diag_c, diag_p)
    v_inv = inv3(v)
    w = mat_t_mat(jc, jp)  # (M, 9, 3)
    y = mat_mat(w, v_inv[pt_idx])  # W_m V_p^-1
    # pair (m, m'): W_m V^-1 W_m'^T into block (c_m, c_m'); S = U - (T + T^T)
    contrib = mat_mat(y[pairs.first], jnp.swapaxes(w[pairs.second], -1, -2))
    t = jax.ops.segment_sum(contrib * pairs.weight[:, None, None], pairs.block,
                            num_segments=num_cameras * num_cameras, indices_are_sorted=True)
    t = t.reshape(num_cameras, num_cameras, CAMERA_SIZE, CAMERA_SIZE)
    t = jnp.transpose(t, (0, 2, 1, 3)).reshape(num_cameras * CAMERA_SIZE, -1)
    s = _block_diagonal(u) - t - t.T
    rhs, vg = _reduced_rhs(jc, jp, blocks, v_inv, cam_idx, pt_idx, num_cameras, run)
    factor = jax.scipy.linalg.cho_factor(s, lower=True)
    dc = jax.scipy.linalg.cho_solve(factor, rhs.reshape(-1)).reshape(num_cameras, CAMERA_SIZE)
    return dc, _back_substitute(jc, jp, blocks, v_inv, vg, dc, cam_idx, pt_idx, num_points, run)


def _block_diagonal(u):
    """(C, 9, 9) blocks -> the (9C, 9C) block-diagonal matrix, without a loop over C."""
    c = u.shape[0]
    eye = jnp.eye(c, dtype=u.dtype)
    return jnp.einsum("ab,aij->aibj", eye, u).reshape(c * CAMERA_SIZE, c * CAMERA_SIZE)


def pcg_step(jc, jp, blocks, diag_c, diag_p, cam_idx, pt_idx, *, maxiter, tol, eta, run=1):
    """Damped step by conjugate gradients on the implicit reduced camera system.

    Arguments as ``dense_step`` (no pairs), run as ``normal_blocks``; maxiter: CG iteration
    cap; tol: stop at ``||residual|| <= tol * ||rhs||`` (0: never); eta: stop at iteration i
    when the quadratic model ``Q(x) = x^T S x - 2 rhs^T x`` gains little,
    ``i (Q_i - Q_{i-1}) / Q_i < eta`` (0: never). The second rule is Ceres' for its
    truncated-Newton LM steps (Nash and Sofer 1990: ``q_tolerance = eta``, 0.1 by default,
    with the residual rule switched off), since an LM step needs the model's decrease, not a
    small residual. S is applied as ``(U + D_c) x - W (V + D_p)^-1 W^T x`` from the Jacobian
    blocks (two passes over the observations), preconditioned by the
    inverses of S's diagonal blocks ``U_c + D_c - sum_m W_m V^-1 W_m^T`` (Schur-Jacobi).
    Returns (dc (C, 9), dp (P, 3), CG iterations ()).
    """
    num_cameras, num_points = blocks.u.shape[0], blocks.v.shape[0]
    u, v = _damped(blocks, diag_c, diag_p)
    v_inv = inv3(v)
    # diagonal blocks of S: U_c - sum_m jc^T (jp V^-1 jp^T) jc over the camera's observations
    inner = mat_mat(mat_mat(jp, v_inv[pt_idx]), jnp.swapaxes(jp, -1, -2))  # (M, 2, 2)
    s_diag = u - camera_gram(jc, mat_mat(inner, jc), cam_idx, num_cameras=num_cameras, run=run)
    # inverted by Cholesky, not jnp.linalg.inv: the blocks are Schur complements of the damped
    # positive definite system, and XLA:CPU compiles the batched LU inverse (its pivoting adds
    # while loops) more slowly (decision record: "Bundle adjustment's compile: closed-form
    # Jacobian blocks, one scatter per kind of block")
    eye = jnp.broadcast_to(jnp.eye(CAMERA_SIZE, dtype=u.dtype), u.shape)
    precond = jax.scipy.linalg.cho_solve((jnp.linalg.cholesky(s_diag), True), eye)

    def apply_s(x):  # x (C, 9)
        wt_x = jax.ops.segment_sum(mat_t_vec(jp, camera_apply(jc, x, cam_idx, run=run)), pt_idx,
                                   num_segments=num_points)
        vw = mat_vec(v_inv, wt_x)
        return mat_vec(u, x) - camera_transpose_sum(jc, mat_vec(jp, vw[pt_idx]), cam_idx,
                                                    num_cameras=num_cameras, run=run)

    def precondition(r):
        return mat_vec(precond, r)

    rhs, vg = _reduced_rhs(jc, jp, blocks, v_inv, cam_idx, pt_idx, num_cameras, run)
    stop = tol * jnp.linalg.norm(rhs)

    def keep_going(carry):
        k, _, r, _, _, _, zeta = carry
        return (k < maxiter) & (jnp.linalg.norm(r) > stop) & ~((eta > 0) & (zeta < eta))

    def cg_iteration(carry):
        k, x, r, p, rz, q_last, _ = carry
        sp = apply_s(p)
        alpha = rz / jnp.vdot(p, sp)
        x, r = x + alpha * p, r - alpha * sp
        z = precondition(r)
        rz_next = jnp.vdot(r, z)
        q = -jnp.vdot(x, rhs + r)  # x^T S x - 2 rhs^T x, as S x = rhs - r
        zeta = (k + 1) * (q - q_last) / q
        return k + 1, x, r, z + (rz_next / rz) * p, rz_next, q, zeta

    z0 = precondition(rhs)
    k, dc, *_ = jax.lax.while_loop(
        keep_going, cg_iteration, (jnp.asarray(0), jnp.zeros_like(rhs), rhs, z0,
                                   jnp.vdot(rhs, z0), jnp.zeros((), rhs.dtype),
                                   jnp.full((), jnp.inf, rhs.dtype)))
    return dc, _back_substitute(jc, jp, blocks, v_inv, vg, dc, cam_idx, pt_idx, num_points, run), k

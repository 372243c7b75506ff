"""The per-pair LED tracking pipeline (dissertation 7.3.2), pure and jitted.

Per camera, in fixed-size search windows (``PipelineConfig.window`` px square, full
resolution): the threshold (7.1) on v = max(R, G, B) (so a red LED, whose luma is low, is seen
like the others): ``I_th = v`` where ``v >= theta_A`` else 0; a Gaussian filter of I_th; blobs
= connected components (``jvtrack.kernels.components``) of ``G(I_th) >= theta_A / 2`` (the
filter drops isolated noisy pixels, which blur below theta_A / 2, and closes gaps in a
saturated spot); blobs filtered by size and dropped when they reach the window's border (a cut
blob has a biased center); the main color by (7.2) from the blob's mean R, G, B; the center
by (7.3) (``jvtrack.kernels.blobs``) over the blob's pixels with w_j = max(v - theta_C, 0) on
the unfiltered v, theta_C = ``center_floor`` below theta_A (``window_blobs``).

The reading of (7.3) chosen: the text's w_j is "the gray value" of the pixel, which on a
thresholded spot puts a plateau of theta_A under every pixel of the blob, so the center is
pulled towards the centroid of the pixel set, which jumps as edge pixels cross the threshold
(pixel locking); weights that fall continuously to 0 at the blob's edge do not jump. The
Gaussian filter and the threshold are kept for detection (which pixels form a blob, and the
blob's color), not for the weights: a filtered image has the same centroid as the unfiltered
one only where nothing is cut, and theta_C below theta_A uses the spot's flanks that the
lightly blurred mask (``G(I_th) >= theta_A / 2``) adds around the thresholded pixels.
docs/decisions/39-led-centers.md has the measurements.

Where the windows go: while tracking, one window per LED per camera around its position
predicted at constant velocity (the LEDs move little between frames), so the cost does not
depend on the frame size; the whole frame only to acquire or re-acquire (first frame, after a
failure, or when the windows fail in this frame): 8 x 8 cell maxima of v, thresholded and
labelled, and a window on each of the ``acquire_windows`` brightest coarse blobs. A blob seen
by two windows counts once (same root pixel).

Stereo: same-color blobs of the two images are matched when their symmetric epipolar distance
(``calibration.epipolar``, undistorted pixels) is below ``epipolar_tol`` px, and triangulated
(``calibration.triangulation.linear``, DLT on undistorted normalized coordinates, as
cv2.triangulatePoints, which tests/stereo/test_pipeline.py compares it with; an LM refinement
per point would be a loop per pair). Post-processing as the text says: points too far from the
table (height outside [height_min, height_max] in the table frame; without a table,
depth outside [near, far] in the left camera) are removed, then points farther than
``max_spread`` from an anchor are removed: with a table, the candidates' average (a
coordinate-wise median, robust to the outliers it is meant to remove); without one, the
candidate nearest to the left camera, since the LEDs' mirror images in the table (same colors,
same triangle, matched in both cameras) lie beyond the LEDs, and with one LED hidden they
would outnumber the LEDs around a median; fewer than one point of some color is a failed frame
(MISSING), more than one (AMBIGUOUS) too. Not in the text: collinear LEDs (DEGENERATE), and a
triangle whose sides differ from the ones learned on earlier frames by more than ``side_tol``
(GEOMETRY), so that a wrong match is reported as a failure, never as a tip. Not in the text
either: the LEDs reported, and the tip and holder frame computed from them, are the triangle
of the learned sides at the pose that best explains both images' centers (``rigid.fit``,
``PipelineConfig.rigid_fit``; the holder is rigid, so three LEDs have 6 unknowns, not 9),
started from the triangulated LEDs.

A failed frame is data: ``StereoPose.ok`` and ``reason`` (``jvtrack.stereo.reasons``), NaN
coordinates. Everything is float32; lengths in the calibration's unit (mm).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from jvtrack.calibration import epipolar, triangulation
from jvtrack.kernels import blobs, components, filters
from jvtrack.stereo import reasons, rigid, tip


@dataclasses.dataclass(frozen=True)
class PipelineConfig:
    """Shapes and code paths (static)."""

    window: int = 48  # search window side, px
    blobs_per_window: int = 3
    cell: int = 8  # acquisition cell side, px
    acquire_windows: int = 8  # windows placed at (re-)acquisition
    blur_radius: int = 3  # Gaussian filter taps each side
    max_pairs: int = 12  # stereo candidate pairs kept after the epipolar test
    rigid_fit: bool = True  # the learned triangle fitted to both images (rigid.fit)


class PipelineParams(NamedTuple):
    """Numeric settings (float32 scalars)."""

    threshold: jax.Array  # theta_A of (7.1) on max(R, G, B), DN
    center_floor: jax.Array  # theta_C: the center's weights are max(v - theta_C, 0), DN
    sigma: jax.Array  # Gaussian filter, px
    min_area: jax.Array  # blob size filter, px
    max_area: jax.Array
    epipolar_tol: jax.Array  # symmetric epipolar distance, px
    height_min: jax.Array  # allowed heights above the table, length unit (with a table)
    height_max: jax.Array
    near: jax.Array  # allowed depths in the left camera (without a table)
    far: jax.Array
    max_spread: jax.Array  # largest distance of an LED from the candidates' average
    side_tol: jax.Array  # largest change of a triangle side from the learned ones
    side_rate: jax.Array  # learning rate of the side lengths (exponential average, after a
    # running mean of the first 1 / side_rate pairs)


def default_params(**overrides) -> PipelineParams:
    """Defaults for the simulated rig (mm, 8-bit frames); keyword overrides by field name."""
    values = dict(
        threshold=100.0, center_floor=70.0, sigma=1.0, min_area=6.0, max_area=1500.0,
        epipolar_tol=2.0,
        height_min=-5.0, height_max=600.0, near=100.0, far=5000.0, max_spread=120.0,
        side_tol=3.0, side_rate=0.1,
    )
    unknown = set(overrides) - set(values)
    if unknown:
        raise ValueError(f"unknown pipeline parameters: {sorted(unknown)}")
    values.update(overrides)
    return PipelineParams(**{k: jnp.float32(v) for k, v in values.items()})


class Geometry(NamedTuple):
    """The calibrated rig, the output frame and the tip in the holder frame (float32)."""

    intrinsics: jax.Array  # (2, 9) left, right
    R: jax.Array  # (3, 3) left -> right
    T: jax.Array  # (3,)
    F: jax.Array  # (3, 3) fundamental matrix on undistorted pixels (left -> right lines)
    T_out_left: jax.Array  # (4, 4) left camera -> output frame (table, or identity)
    has_table: jax.Array  # () bool, the output frame is the table's (height check)
    tip_holder: jax.Array  # (3,) tip in the holder frame ((0, 0, D) for (7.7))


def make_geometry(stereo_rig, *, T_table_left=None, tip_offset=0.0, tip_holder=None):
    """Geometry from a ``rig.StereoRig`` (numpy), an optional table transform (4, 4) and the
    tip: ``tip_holder`` (3,) from a pivot calibration, or (0, 0, tip_offset) (7.7)."""
    intr = np.asarray(stereo_rig.intrinsics, np.float64)
    with jax.enable_x64(True):
        f = np.asarray(epipolar.fundamental(intr[0], intr[1], stereo_rig.R, stereo_rig.T))
    th = np.array([0.0, 0.0, tip_offset]) if tip_holder is None else np.asarray(tip_holder)
    m = np.eye(4) if T_table_left is None else np.asarray(T_table_left, np.float64)
    return Geometry(
        intrinsics=jnp.asarray(intr, jnp.float32), R=jnp.asarray(stereo_rig.R, jnp.float32),
        T=jnp.asarray(stereo_rig.T, jnp.float32), F=jnp.asarray(f, jnp.float32),
        T_out_left=jnp.asarray(m, jnp.float32), has_table=jnp.bool_(T_table_left is not None),
        tip_holder=jnp.asarray(th, jnp.float32),
    )


class TrackState(NamedTuple):
    """Carried between pairs."""

    uv: jax.Array  # (2, 3, 2) last LED pixels [camera, red/green/blue, (x, y)]
    vel: jax.Array  # (2, 3, 2) px per pair
    locked: jax.Array  # () bool, the last pair was tracked (windows can be used)
    sides: jax.Array  # (3,) learned |r - g|, |g - b|, |b - r|, length unit
    sides_seen: jax.Array  # () int32 tracked pairs the sides were learned from
    misses: jax.Array  # () int32 consecutive GEOMETRY failures (10 reset the sides)


class StereoPose(NamedTuple):
    """One pair's result (NaN coordinates when not ok)."""

    ok: jax.Array  # () bool
    reason: jax.Array  # () int32 reasons code
    leds: jax.Array  # (3, 3) red, green, blue in the output frame
    tip: jax.Array  # (3,) per-frame tip (7.7 / holder frame)
    direction: jax.Array  # (3,) T / |T| (7.6)
    rotation: jax.Array  # (3, 3) holder -> output frame (tip.holder_frame)
    uv: jax.Array  # (2, 3, 2) the LEDs' detected centers in both images, px
    acquired: jax.Array  # () bool, the whole frame was searched


def init_state() -> TrackState:
    """Nothing tracked yet: the first pair acquires on the whole frame."""
    return TrackState(
        uv=jnp.zeros((2, 3, 2), jnp.float32), vel=jnp.zeros((2, 3, 2), jnp.float32),
        locked=jnp.bool_(False), sides=jnp.zeros(3, jnp.float32),
        sides_seen=jnp.int32(0), misses=jnp.int32(0),
    )


class _Candidates(NamedTuple):
    xy: jax.Array  # (K, 2) image px
    color: jax.Array  # (K,) int32
    valid: jax.Array  # (K,) bool


def _crops(frames, i, origins, cfg):
    """Windows (N, S, S, 3) of frame i of frames (T, H, W, 3) at integer origins (N, 2)
    [row, col], clamped inside the image, and the clamped origins. Read straight from the
    stack: no copy of the frame."""
    h, w = frames.shape[1:3]
    s = cfg.window
    origins = jnp.clip(origins, 0, jnp.array([h - s, w - s], jnp.int32))
    crops = jax.vmap(
        lambda o: lax.dynamic_slice(frames, (i, o[0], o[1], 0), (1, s, s, 3))[0]
    )(origins)
    return crops, origins


class WindowBlobs(NamedTuple):
    """Blob candidates of one search window (B = ``PipelineConfig.blobs_per_window``)."""

    center: jax.Array  # (B, 2) float32 (x, y) center (7.3), window px
    color: jax.Array  # (B,) int32 main color (7.2): 0 red, 1 green, 2 blue
    valid: jax.Array  # (B,) bool, a blob of the allowed size that does not reach the border
    root: jax.Array  # (B,) int32 flat index of the blob's root pixel in the window


def window_blobs(crop, *, config, params) -> WindowBlobs:
    """Detect the LED blobs of one search window and their sub-pixel centers.

    crop: (S, S, 3) uint8 or float32 RGB window; config: PipelineConfig (static);
    params: PipelineParams. Detection: v = max(R, G, B), I_th of (7.1) with theta_A
    (``threshold``), the components of ``G(I_th) >= theta_A / 2`` (G: the Gaussian filter,
    ``sigma``), the size filter and the border rule. Center of blob i (7.3):
    ``sum_j w_j (x_j, y_j) / sum_j w_j`` over the blob's pixels, w_j = max(v_j - theta_C, 0)
    on the unfiltered v (theta_C = ``center_floor``; the module docstring gives the reading).
    Pixel (x, y) covers [x - 0.5, x + 0.5): centers are in OpenCV's pixel convention.
    """
    crop = jnp.asarray(crop).astype(jnp.float32)
    v = jnp.max(crop, axis=-1)
    ith = jnp.where(v >= params.threshold, v, 0.0)  # (7.1)
    g = filters.gaussian_blur(ith, sigma=params.sigma, radius=config.blur_radius)
    labels = components.connected_components(g >= 0.5 * params.threshold)
    weights = jnp.maximum(v - params.center_floor, 0.0)
    b = blobs.blob_stats(labels, weights, crop, max_blobs=config.blobs_per_window,
                         min_area=params.min_area, max_area=params.max_area)
    return WindowBlobs(center=b.center, color=blobs.main_color(b.color),
                       valid=b.valid & ~b.touches, root=b.root)


def _window_blobs(crops, origins, valid_windows, width, cfg, params):
    """Candidates of windows (N, S, S, 3) at origins (N, 2) of images ``width`` px wide; one
    vmapped pass (so one connected-components loop) for all windows of both cameras."""
    s = cfg.window

    def one(crop, origin):
        b = window_blobs(crop, config=cfg, params=params)
        ry, rx = jnp.divmod(b.root, s)
        key = (origin[0] + ry) * width + origin[1] + rx
        xy = b.center + origin[::-1].astype(jnp.float32)
        return xy, b.color, b.valid, key

    xy, color, valid, key = jax.vmap(one)(crops, origins)
    return xy, color, valid & valid_windows[:, None], key


def _dedup(xy, color, valid, key):
    """Flatten one camera's (N, B) window candidates to (N * B,); a blob seen by two windows
    (same root key) is kept once."""
    xy, color, valid, key = (a.reshape((-1,) + a.shape[2:]) for a in (xy, color, valid, key))
    k = key.shape[0]
    earlier = jnp.tril(jnp.ones((k, k), bool), -1)
    dup = jnp.any(earlier & (key[:, None] == key[None, :]) & valid[None, :], axis=1)
    return _Candidates(xy=xy, color=color, valid=valid & ~dup)


def _acquire_origins(frames, i, cfg, params):
    """Window origins (N, 2) [row, col] on the brightest coarse blobs of frame i of frames
    (T, H, W, 3), and their validity."""
    image = lax.dynamic_index_in_dim(frames, i, keepdims=False)
    h, w = image.shape[:2]
    c = cfg.cell
    hc, wc = h // c, w // c
    # max(R, G, B) and the cell maximum in one reduction of the uint8 frame (cells of c rows
    # by 3c contiguous bytes): one pass over the frame instead of the channel maximum first,
    # then the cells
    cells = jnp.max(image[: hc * c, : wc * c].reshape(hc, c, wc, 3 * c), axis=(1, 3))
    cells = cells.astype(jnp.float32)
    labels = components.connected_components(cells >= params.threshold).reshape(-1)
    n = hc * wc
    yy, xx = jnp.divmod(jnp.arange(n, dtype=jnp.int32), wc)
    wt = cells.reshape(-1)
    sums = jnp.zeros((n + 1, 3), jnp.float32).at[labels].add(
        jnp.stack([wt, wt * (xx * c + 0.5 * (c - 1)), wt * (yy * c + 0.5 * (c - 1))], -1)
    )[1:]
    score, idx = lax.top_k(sums[:, 0], cfg.acquire_windows)
    center = sums[idx, 1:] / jnp.maximum(score, 1e-6)[:, None]  # (x, y)
    origin = jnp.round(center[:, ::-1] - 0.5 * (cfg.window - 1)).astype(jnp.int32)
    return origin, score > 0


def _track_origins(uv_cam, vel_cam, cfg):
    pred = uv_cam + vel_cam
    return jnp.round(pred[:, ::-1] - 0.5 * (cfg.window - 1)).astype(jnp.int32)


def _to_output(points_l, geom):
    """Points (..., 3) in the left camera frame -> the output frame (``geom.T_out_left``)."""
    return points_l @ geom.T_out_left[:3, :3].T + geom.T_out_left[:3, 3]


def _analyze(cl, cr, geom, state, cfg, params, acquired):
    """Match, triangulate, post-process and compute the tip of one pair's candidates."""
    kl, kr = cl.xy.shape[0], cr.xy.shape[0]
    # both cameras' undistortion in one vmapped Newton loop (epipolar.undistorted_pixels)
    both = jnp.stack([jnp.pad(cl.xy, ((0, kr), (0, 0))), jnp.pad(cr.xy, ((kl, 0), (0, 0)))])
    und = jax.vmap(epipolar.undistorted_pixels)(both, geom.intrinsics)
    ul, ur = und[0, :kl], und[1, kl:]
    pl = jnp.repeat(ul, kr, axis=0)
    pr = jnp.tile(ur, (kl, 1))
    dist = epipolar.symmetric_epipolar_distance(pl, pr, geom.F).reshape(kl, kr)
    pair_ok = (
        cl.valid[:, None] & cr.valid[None, :] & (cl.color[:, None] == cr.color[None, :])
        & (dist < params.epipolar_tol)
    ).reshape(-1)
    m = cfg.max_pairs
    idx = jnp.nonzero(pair_ok, size=m, fill_value=0)[0]
    live = jnp.arange(m) < jnp.sum(pair_ok)
    il, ir = idx // kr, idx % kr
    color = cl.color[il]
    fx = geom.intrinsics[:, :2]
    cxy = geom.intrinsics[:, 2:4]
    xy_l = (ul[il] - cxy[0]) / fx[0]
    xy_r = (ur[ir] - cxy[1]) / fx[1]
    rots = jnp.stack([jnp.eye(3, dtype=jnp.float32), geom.R])
    trans = jnp.stack([jnp.zeros(3, jnp.float32), geom.T])
    vis = jnp.ones(2, jnp.float32)
    pts_l = jax.vmap(lambda a, b: triangulation.linear(jnp.stack([a, b]), rots, trans, vis))(
        xy_l, xy_r
    )
    pts = _to_output(pts_l, geom)
    height_ok = (pts[:, 2] >= params.height_min) & (pts[:, 2] <= params.height_max)
    depth_ok = (pts_l[:, 2] >= params.near) & (pts_l[:, 2] <= params.far)
    keep = live & jnp.where(geom.has_table, height_ok, depth_ok) & jnp.all(jnp.isfinite(pts), -1)
    median = jnp.nanmedian(jnp.where(keep[:, None], pts, jnp.nan), axis=0)
    nearest = pts[jnp.argmin(jnp.where(keep, pts_l[:, 2], jnp.inf))]
    anchor = jnp.where(geom.has_table, median, nearest)
    keep = keep & (jnp.linalg.norm(pts - anchor, axis=-1) <= params.max_spread)
    of_color = keep[None, :] & (color[None, :] == jnp.arange(3)[:, None])  # (3, M)
    count = jnp.sum(of_color, axis=1)
    pick = jnp.argmax(of_color, axis=1)
    leds = pts[pick]
    sides = jnp.linalg.norm(leds - jnp.roll(leds, -1, axis=0), axis=-1)
    normal_len = jnp.linalg.norm(tip.normal(leds))
    degenerate = normal_len <= 1e-3 * jnp.sum(sides) ** 2
    known = state.sides_seen > 0
    geometry_bad = known & (jnp.max(jnp.abs(sides - state.sides)) > params.side_tol)
    reason = jnp.select(
        [jnp.any(count == 0), jnp.any(count > 1), degenerate, geometry_bad],
        [reasons.MISSING, reasons.AMBIGUOUS, reasons.DEGENERATE, reasons.GEOMETRY],
        reasons.OK,
    ).astype(jnp.int32)
    ok = reason == reasons.OK
    if cfg.rigid_fit:  # the first pair (nothing learned yet) fits its own sides
        xy = jnp.stack([xy_l[pick], xy_r[pick]])
        leds_l = rigid.fit(pts_l[pick], xy, geom.R, geom.T, fx,
                           jnp.where(known, state.sides, sides))
        leds = _to_output(leds_l, geom)
    rot, center = tip.holder_frame(leds)
    tip_position = center + rot @ geom.tip_holder
    nan = jnp.float32(jnp.nan)
    uv_out = jnp.stack([cl.xy[il[pick]], cr.xy[ir[pick]]])
    return StereoPose(
        ok=ok,
        reason=reason,
        leds=jnp.where(ok, leds, nan),
        tip=jnp.where(ok, tip_position, nan),
        direction=jnp.where(ok, rot[:, 2], nan),
        rotation=jnp.where(ok, rot, nan),
        uv=jnp.where(ok, uv_out, nan),
        acquired=jnp.bool_(acquired),
    ), sides


def _detect(lefts, rights, i, geom, state, cfg, params, *, acquire):
    if acquire:
        (ol, vl), (orr, vr) = (_acquire_origins(f, i, cfg, params) for f in (lefts, rights))
    else:
        ol, orr = (_track_origins(state.uv[c], state.vel[c], cfg) for c in (0, 1))
        vl = vr = jnp.ones(3, bool)
    crops_l, ol = _crops(lefts, i, ol, cfg)
    crops_r, orr = _crops(rights, i, orr, cfg)
    n = ol.shape[0]
    out = _window_blobs(jnp.concatenate([crops_l, crops_r]), jnp.concatenate([ol, orr]),
                        jnp.concatenate([vl, vr]), lefts.shape[2], cfg, params)
    cl = _dedup(*(a[:n] for a in out))
    cr = _dedup(*(a[n:] for a in out))
    return _analyze(cl, cr, geom, state, cfg, params, acquire)


def _failed(state):
    """The result of not trying the windows (nothing tracked before)."""
    nan = jnp.float32(jnp.nan)
    pose = StereoPose(
        ok=jnp.bool_(False), reason=jnp.int32(reasons.MISSING),
        leds=jnp.full((3, 3), nan), tip=jnp.full(3, nan), direction=jnp.full(3, nan),
        rotation=jnp.full((3, 3), nan), uv=jnp.full((2, 3, 2), nan),
        acquired=jnp.bool_(False),
    )
    return pose, state.sides


def _step(state, lefts, rights, i, geom, config, params):
    """step on frame i of two stacks (T, H, W, 3)."""
    track = functools.partial(_detect, lefts, rights, i, geom, state, config, params)
    # windows if something is tracked; the whole frame (traced once) if that failed or was
    # not tried
    pose, sides = lax.cond(state.locked, lambda: track(acquire=False), lambda: _failed(state))
    pose, sides = lax.cond(pose.ok, lambda: (pose, sides), lambda: track(acquire=True))
    ok = pose.ok
    # the mean of the pairs seen while they are fewer than 1 / side_rate, then the average
    rate = jnp.maximum(1.0 / (state.sides_seen + 1).astype(jnp.float32), params.side_rate)
    new_sides = jnp.where(ok, state.sides + rate * (sides - state.sides), state.sides)
    misses = jnp.where(pose.reason == reasons.GEOMETRY, state.misses + 1, 0)
    reset = misses >= 10
    new_state = TrackState(
        uv=jnp.where(ok, pose.uv, state.uv),
        vel=jnp.where(ok & state.locked, pose.uv - state.uv, jnp.zeros_like(state.vel)),
        locked=ok,
        sides=jnp.where(reset, 0.0, new_sides),
        sides_seen=jnp.where(reset, 0, state.sides_seen + ok.astype(jnp.int32)),
        misses=jnp.where(reset, 0, misses),
    )
    return new_state, pose


def _check(left, right):
    if left.shape != right.shape or left.ndim != 3 or left.shape[2] != 3:
        raise ValueError(f"stereo step: left {left.shape} and right {right.shape} must be "
                         "equal (H, W, 3) frames")


def step(state, left, right, geom, *, config, params):
    """Track one stereo pair.

    state: TrackState; left, right: (H, W, 3) uint8 RGB frames (H, W >= config.window);
    geom: Geometry; config: PipelineConfig (static); params: PipelineParams.
    Returns (state, StereoPose). The windows are tried first when the last pair was tracked;
    the whole frame is searched when they were not, or when they fail.
    """
    _check(left, right)
    return _step(state, left[None], right[None], 0, geom, config, params)


step_jit = jax.jit(step, static_argnames="config")


def track_sequence(lefts, rights, geom, *, config=None, params=None, state=None):
    """Track frames in memory (numpy (T, H, W, 3) uint8 each, ideally 64-byte aligned:
    ``sequences.empty_frames``) pair by pair with ``step_jit``, the one compiled function that
    the stream tracker uses too (a ``lax.scan`` over the pairs would be a second compilation of
    the same step for every sequence length, for a saving of about 20 us of dispatch per pair).
    Returns StereoPose of numpy arrays with a leading T axis."""
    config = config or PipelineConfig()
    params = params or default_params()
    n = len(lefts)
    if len(rights) != n:
        raise ValueError(f"left has {n} frames but right has {len(rights)}")
    state = init_state() if state is None else state
    outs = []
    for i in range(n):
        state, pose = step_jit(state, jax.device_put(lefts[i], may_alias=True),
                               jax.device_put(rights[i], may_alias=True), geom,
                               config=config, params=params)
        outs.append(pose)
    return jax.tree_util.tree_map(lambda *xs: np.stack([np.asarray(x) for x in xs]), *outs)

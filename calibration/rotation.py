"""Rotations: omega-phi-kappa angles (dissertation eq. 3.19) and Rodrigues vectors.

Every function works in the dtype of its input (use float64 for calibration) and broadcasts
over leading axes: angles and rotation vectors are ``(..., 3)``, matrices ``(..., 3, 3)``.
All functions are differentiable everywhere they are defined; the small-angle and near-pi
cases use Taylor or symmetric-part branches selected with ``jnp.where`` on safe inputs, so
gradients at the zero rotation are finite.

Omega-phi-kappa, as the dissertation writes it (3.19). The text names the product
``R = Rx Ry Rz`` of

    Rx = [[1, 0, 0], [0, cos w, sin w], [0, -sin w, cos w]]
    Ry = [[cos p, 0, -sin p], [0, 1, 0], [sin p, 0, cos p]]
    Rz = [[cos k, sin k, 0], [-sin k, cos k, 0], [0, 0, 1]]

but the expanded matrix it then prints (``m11 = cos p cos k``, ``m31 = sin p``,
``m32 = -sin w cos p``, ...) is the product ``Rz @ Ry @ Rx`` of those factors (the classic
photogrammetric ``M = M_kappa M_phi M_omega``). The collinearity equations (3.20) use the
expanded ``m_ij``, so that is the reading implemented here: ``opk_to_matrix`` returns the
expanded matrix, which maps object-space offsets ``X - X_L`` to photo coordinates
(``x_p = M (X - X_L)``). Tested against both the printed expansion and ``Rz @ Ry @ Rx``.

Rodrigues vectors follow ``cv2.Rodrigues``: ``rvec = theta * axis``, with ``matrix_to_rodrigues``
returning the angle in ``[0, pi]``.
"""

import jax.numpy as jnp

# Rotation from the photogrammetric photo frame (x right, y up, z towards the viewer, the
# camera looking down -z) to OpenCV's camera frame (x right, y down, z forward): R_cv = F @ M.
PHOTO_TO_OPENCV = ((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0))

_SMALL_ANGLE_SQ = 1e-6  # below this theta^2 the Taylor branches are exact to float64 precision
_SERIES_ANGLE_SQ = 1e-2  # (t - sin t) / t^3 by its series below this (4 terms: exact)


def skew(v):
    """Cross-product matrix: ``skew(v) @ u == cross(v, u)``.

    v: (..., 3). Returns (..., 3, 3) in v's dtype.
    """
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    zero = jnp.zeros_like(x)
    return jnp.stack(
        [
            jnp.stack([zero, -z, y], axis=-1),
            jnp.stack([z, zero, -x], axis=-1),
            jnp.stack([-y, x, zero], axis=-1),
        ],
        axis=-2,
    )


def opk_to_matrix(opk):
    """Rotation matrix M(omega, phi, kappa) of eq. 3.19 (the printed expansion, = Rz Ry Rx).

    opk: (..., 3) angles [omega, phi, kappa] in radians (rotations about x, y, z).
    Returns (..., 3, 3) ``M`` with ``x_photo = M @ (X - X_L)``.
    """
    so, sp, sk = jnp.sin(opk[..., 0]), jnp.sin(opk[..., 1]), jnp.sin(opk[..., 2])
    co, cp, ck = jnp.cos(opk[..., 0]), jnp.cos(opk[..., 1]), jnp.cos(opk[..., 2])
    row1 = jnp.stack([cp * ck, so * sp * ck + co * sk, -co * sp * ck + so * sk], axis=-1)
    row2 = jnp.stack([-cp * sk, -so * sp * sk + co * ck, co * sp * sk + so * ck], axis=-1)
    row3 = jnp.stack([sp, -so * cp, co * cp], axis=-1)
    return jnp.stack([row1, row2, row3], axis=-2)


def matrix_to_opk(matrix):
    """Inverse of ``opk_to_matrix``: angles with phi in [-pi/2, pi/2].

    matrix: (..., 3, 3) rotation. Returns (..., 3) [omega, phi, kappa] radians. At
    phi = +-pi/2 (gimbal lock) omega and kappa are not separable; the result is one valid
    decomposition there but its gradient is not meaningful.
    """
    m11, m21 = matrix[..., 0, 0], matrix[..., 1, 0]
    m31, m32, m33 = matrix[..., 2, 0], matrix[..., 2, 1], matrix[..., 2, 2]
    omega = jnp.arctan2(-m32, m33)
    phi = jnp.arctan2(m31, jnp.sqrt(m11**2 + m21**2))
    kappa = jnp.arctan2(-m21, m11)
    return jnp.stack([omega, phi, kappa], axis=-1)


def rodrigues_to_matrix(rvec):
    """Rotation matrix of a Rodrigues vector, as ``cv2.Rodrigues(rvec)[0]``.

    rvec: (..., 3) axis * angle (radians). Returns (..., 3, 3).
    ``R = I + sin(t)/t K + (1 - cos t)/t^2 K^2`` with ``K = skew(rvec)``; the second
    coefficient is computed as ``2 sin^2(t/2) / t^2`` (no cancellation) and both switch to their
    Taylor series below ``t^2 = 1e-6``, so value and gradient are exact at ``rvec = 0``.
    """
    theta_sq = jnp.sum(rvec**2, axis=-1)
    small = theta_sq < _SMALL_ANGLE_SQ
    theta = jnp.sqrt(jnp.where(small, 1.0, theta_sq))
    a = jnp.where(small, 1.0 - theta_sq / 6.0 + theta_sq**2 / 120.0, jnp.sin(theta) / theta)
    return _skew_polynomial(rvec, a, _versine_coefficient(theta_sq))


def _versine_coefficient(theta_sq):
    """``(1 - cos t) / t^2`` (...) of ``t^2`` (...): ``2 sin^2(t/2) / t^2`` (no cancellation),
    its Taylor series below ``t^2 = 1e-6``."""
    small = theta_sq < _SMALL_ANGLE_SQ
    safe_sq = jnp.where(small, 1.0, theta_sq)
    return jnp.where(small, 0.5 - theta_sq / 24.0 + theta_sq**2 / 720.0,
                     2.0 * jnp.sin(0.5 * jnp.sqrt(safe_sq)) ** 2 / safe_sq)


def _skew_polynomial(rvec, a, b):
    """``I + a K + b K^2`` (..., 3, 3) with ``K = skew(rvec)``; a, b (...)."""
    k = skew(rvec)
    eye = jnp.eye(3, dtype=k.dtype)
    return eye + a[..., None, None] * k + b[..., None, None] * (k @ k)


def rodrigues_left_jacobian(rvec):
    """Left Jacobian of SO(3) at a Rodrigues vector: ``d(R(r) X)/dr = -skew(R(r) X) J(r)``.

    rvec: (..., 3). Returns (..., 3, 3) ``J = I + (1 - cos t)/t^2 K + (t - sin t)/t^3 K^2``
    with ``K = skew(rvec)``: ``R(r + d) = R(J d) R(r)`` to first order in d. The second
    coefficient switches to its Taylor series below ``t^2 = 1e-2``, where ``t - sin t`` would
    lose more than three digits to cancellation.
    """
    theta_sq = jnp.sum(rvec**2, axis=-1)
    series = theta_sq < _SERIES_ANGLE_SQ
    safe_sq = jnp.where(series, 1.0, theta_sq)
    theta = jnp.sqrt(safe_sq)
    b = jnp.where(series,
                  1.0 / 6.0 - theta_sq / 120.0 + theta_sq**2 / 5040.0 - theta_sq**3 / 362880.0,
                  (theta - jnp.sin(theta)) / (safe_sq * theta))
    return _skew_polynomial(rvec, _versine_coefficient(theta_sq), b)


def matrix_to_rodrigues(matrix):
    """Rodrigues vector of a rotation matrix, as ``cv2.Rodrigues(R)[0].ravel()``.

    matrix: (..., 3, 3) rotation (orthonormal, det +1). Returns (..., 3), angle in [0, pi].
    Three branches, chosen with ``jnp.where`` on safe inputs: small angles (Taylor series of
    ``t / (2 sin t)``), the generic case, and angles near pi (axis from the symmetric part,
    sign from the antisymmetric part; at exactly pi the sign is arbitrary, as in cv2).
    """
    vee = jnp.stack(
        [
            matrix[..., 2, 1] - matrix[..., 1, 2],
            matrix[..., 0, 2] - matrix[..., 2, 0],
            matrix[..., 1, 0] - matrix[..., 0, 1],
        ],
        axis=-1,
    )  # = 2 sin(t) axis
    trace = matrix[..., 0, 0] + matrix[..., 1, 1] + matrix[..., 2, 2]
    cos_t = jnp.clip(0.5 * (trace - 1.0), -1.0, 1.0)
    small = (1.0 - cos_t) < 0.5 * _SMALL_ANGLE_SQ  # theta^2 < 1e-6
    # |vee| is not differentiable at 0 (identity); the small branch does not use it.
    sin_t = 0.5 * jnp.linalg.norm(jnp.where(small[..., None], 1.0, vee), axis=-1)
    theta = jnp.arctan2(sin_t, cos_t)

    near_pi = cos_t < -0.9  # theta > ~154 degrees: sin(t) too small to divide by
    generic = ~(small | near_pi)

    # Small angles: t / (2 sin t) = 1/2 + t^2/12 + 7 t^4/720.
    t_sq = jnp.where(small, 2.0 * (1.0 - cos_t), 0.0)
    small_scale = 0.5 + t_sq / 12.0 + 7.0 * t_sq**2 / 720.0
    # Generic: t / (2 sin t).
    safe_sin = jnp.where(generic, sin_t, 1.0)
    generic_scale = jnp.where(generic, theta, 1.0) / (2.0 * safe_sin)
    rvec_vee = jnp.where(small, small_scale, generic_scale)[..., None] * vee

    # Near pi: sym = (R + R^T)/2 - cos(t) I = (1 - cos t) n n^T; take the column of the
    # largest diagonal entry, normalize, orient along vee.
    eye = jnp.eye(3, dtype=matrix.dtype)
    sym = 0.5 * (matrix + jnp.swapaxes(matrix, -1, -2)) - cos_t[..., None, None] * eye
    sym = jnp.where(near_pi[..., None, None], sym, eye)
    diag = jnp.diagonal(sym, axis1=-2, axis2=-1)
    col = jnp.argmax(diag, axis=-1)
    axis = jnp.take_along_axis(sym, col[..., None, None], axis=-1)[..., 0]
    axis = axis / jnp.linalg.norm(axis, axis=-1, keepdims=True)
    sign = jnp.where(jnp.sum(axis * vee, axis=-1) < 0, -1.0, 1.0)
    rvec_pi = (sign * theta)[..., None] * axis

    return jnp.where(near_pi[..., None], rvec_pi, rvec_vee)


def opk_to_rodrigues(opk):
    """Omega-phi-kappa (3.19) to the Rodrigues vector of the same matrix M.

    opk: (..., 3) radians. Returns (..., 3).
    """
    return matrix_to_rodrigues(opk_to_matrix(opk))


def rodrigues_to_opk(rvec):
    """Rodrigues vector to omega-phi-kappa angles of the same matrix (see ``matrix_to_opk``).

    rvec: (..., 3). Returns (..., 3) radians.
    """
    return matrix_to_opk(rodrigues_to_matrix(rvec))


def opk_to_opencv(opk, center):
    """Photogrammetric exterior orientation -> OpenCV ``(R, tvec)``.

    opk: (..., 3) omega, phi, kappa (radians) of M in eq. 3.19; center: (..., 3) the
    projection center ``(X_L, Y_L, Z_L)`` in world units. Returns ``R`` (..., 3, 3) and
    ``tvec`` (..., 3) with ``X_cam_cv = R @ X_world + tvec``; ``R = PHOTO_TO_OPENCV @ M``
    (the photo frame looks down its -z axis with y up, OpenCV's camera looks down +z with y
    down), ``tvec = -R @ center``.
    """
    flip = jnp.asarray(PHOTO_TO_OPENCV, dtype=opk.dtype)
    r = flip @ opk_to_matrix(opk)
    return r, -jnp.einsum("...ij,...j->...i", r, center)


def opencv_to_opk(matrix, tvec):
    """Inverse of ``opk_to_opencv``.

    matrix: (..., 3, 3) OpenCV world->camera rotation; tvec: (..., 3).
    Returns ``opk`` (..., 3) radians and ``center`` (..., 3) world units.
    """
    flip = jnp.asarray(PHOTO_TO_OPENCV, dtype=matrix.dtype)
    center = -jnp.einsum("...ji,...j->...i", matrix, tvec)
    return matrix_to_opk(flip @ matrix), center


def nearest_rotation(matrix):
    """Closest rotation (Frobenius norm) to a 3x3 matrix, by SVD with det fixed to +1.

    matrix: (..., 3, 3). Returns (..., 3, 3).
    """
    u, _, vt = jnp.linalg.svd(matrix)
    d = jnp.sign(jnp.linalg.det(u @ vt))
    fix = jnp.ones(matrix.shape[:-1], matrix.dtype).at[..., 2].set(d)
    return (u * fix[..., None, :]) @ vt

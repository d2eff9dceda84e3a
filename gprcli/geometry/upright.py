"""Relative pose of two upright panoramas from bearing correspondences (3 DoF, translation up to scale).

Both cameras stand upright at the same height, so (``shared/DESIGN.md`` section 3)
``p_A = R_y(theta) p_B + t`` with ``t = (sin phi, 0, cos phi) * |t|``: camera B's centre seen from A at
longitude ``phi``. From bearings alone ``|t|`` is unknown, which leaves two unknowns, (theta, phi).

Epipolar constraint for unit bearings f_A ~ p_A, f_B ~ p_B: ``f_A . (t x R f_B) = 0``, i.e. ``E = [t]x R``.
Writing ``n = (R f_B) x f_A``, every correspondence requires ``t . n = 0``; with t in the XZ plane two
correspondences need ``n1_x n2_z - n1_z n2_x = 0``, which reduces to ``D cos theta + E sin theta + F = 0``
(closed form, two rotations); t is then orthogonal to (n_x, n_z) and its sign is fixed by cheirality
(points in front of both cameras).

All functions are vectorised numpy over hypotheses (leading axis K) and correspondences (axis M).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gprcli.errors import GeometryError


def rotate_y(points: np.ndarray, theta: np.ndarray | float) -> np.ndarray:
    """R_y(theta) on 3D points (..., 3): (X, Z) -> (X c + Z s, -X s + Z c), Y unchanged.

    ``theta`` broadcasts against ``points[..., 0]``; it adds theta to the longitude.
    """
    c, s = np.cos(theta), np.sin(theta)
    x, y, z = points[..., 0], points[..., 1], points[..., 2]
    return np.stack([x * c + z * s, np.broadcast_to(y, np.broadcast(x, c).shape), -x * s + z * c], -1)


def direction_from_angle(phi: np.ndarray | float) -> np.ndarray:
    """Unit translation (..., 3) = (sin phi, 0, cos phi): the direction of longitude phi in A's frame."""
    phi = np.asarray(phi, dtype=np.float64)
    return np.stack([np.sin(phi), np.zeros_like(phi), np.cos(phi)], -1)


def essential_matrix(theta: np.ndarray | float, phi: np.ndarray | float) -> np.ndarray:
    """E = [t]x R_y(theta) (..., 3, 3) with t = (sin phi, 0, cos phi); f_A^T E f_B = 0 for a match."""
    theta, phi = np.broadcast_arrays(np.asarray(theta, np.float64), np.asarray(phi, np.float64))
    t = direction_from_angle(phi)
    tx = np.zeros(theta.shape + (3, 3))
    tx[..., 0, 1], tx[..., 0, 2] = -t[..., 2], t[..., 1]
    tx[..., 1, 0], tx[..., 1, 2] = t[..., 2], -t[..., 0]
    tx[..., 2, 0], tx[..., 2, 1] = -t[..., 1], t[..., 0]
    c, s = np.cos(theta), np.sin(theta)
    r = np.zeros(theta.shape + (3, 3))
    r[..., 0, 0], r[..., 0, 2], r[..., 1, 1], r[..., 2, 0], r[..., 2, 2] = c, s, 1.0, -s, c
    return tx @ r


def _normal_coefficients(fa: np.ndarray, fb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """n = (R f_B) x f_A has n_x, n_z linear in (cos, sin, 1) of theta: coefficient arrays (..., 3)."""
    ax, ay, az = fa[..., 0], fa[..., 1], fa[..., 2]
    bx, by, bz = fb[..., 0], fb[..., 1], fb[..., 2]
    # R f_B = (bx c + bz s, by, -bx s + bz c)
    # n_x = g_y a_z - g_z a_y = by az - ay (-bx s + bz c);  n_z = g_x a_y - g_y a_x = ay (bx c + bz s) - by ax
    nx = np.stack([-ay * bz, ay * bx, by * az], -1)
    nz = np.stack([ay * bx, ay * bz, -by * ax], -1)
    return nx, nz


def solve_two_point(fa: np.ndarray, fb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Minimal solver: rotations consistent with two bearing correspondences (closed form).

    The condition ``n1_x n2_z - n1_z n2_x = 0`` has a quadratic part ``g1_x g2_z - g1_z g2_x`` (the 2D
    cross product of the rotated B bearings), which a yaw leaves unchanged; so it reduces to
    ``D cos theta + E sin theta + F = 0`` with the two solutions ``atan2(E, D) +- acos(-F / hypot(D, E))``.

    Args:
        fa, fb: (K, 2, 3) unit bearings of K samples of two correspondences, in A's and B's frames.
    Returns:
        theta (K, 2) radians and valid (K, 2) bool (no real solution when |F| > hypot(D, E)).
    """
    nx, nz = _normal_coefficients(fa, fb)  # (K, 2, 3) as (cos, sin, 1) coefficients
    p1x, p1z, p2x, p2z = nx[:, 0], nz[:, 0], nx[:, 1], nz[:, 1]

    def prod(p: np.ndarray, q: np.ndarray) -> np.ndarray:
        # (a c + b s + g)(a' c + b' s + g') -> [cc, ss, c, s, 1]; the cs terms cancel in the difference.
        a, b, g = p[:, 0], p[:, 1], p[:, 2]
        a2, b2, g2 = q[:, 0], q[:, 1], q[:, 2]
        return np.stack([a * a2, b * b2, a * g2 + g * a2, b * g2 + g * b2, g * g2], -1)

    coef = prod(p1x, p2z) - prod(p1z, p2x)
    d, e = coef[:, 2], coef[:, 3]
    f = coef[:, 4] + 0.5 * (coef[:, 0] + coef[:, 1])  # cc and ss coefficients are equal: a constant
    r = np.hypot(d, e)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = -f / r
    valid = (r > 1e-15) & (np.abs(ratio) <= 1.0 + 1e-9)
    half = np.arccos(np.clip(np.where(valid, ratio, 0.0), -1.0, 1.0))
    base = np.arctan2(e, d)
    theta = np.stack([base + half, base - half], -1)
    return theta, np.stack([valid, valid], -1)


def translation_for_rotation(theta: np.ndarray, fa: np.ndarray, fb: np.ndarray) -> np.ndarray:
    """Translation direction angle phi (mod pi) orthogonal to both samples' normals for a rotation.

    Args:
        theta: (K, S) rotations; fa, fb: (K, 2, 3) the two sample correspondences.
    Returns:
        phi (K, S), sign undetermined (phi and phi + pi explain the sample equally).
    """
    nx, nz = _normal_coefficients(fa, fb)  # (K, 2, 3)
    basis = np.stack([np.cos(theta), np.sin(theta), np.ones_like(theta)], -1)  # (K, S, 3)
    n_x = np.einsum("ksc,kjc->ksj", basis, nx)  # (K, S, 2)
    n_z = np.einsum("ksc,kjc->ksj", basis, nz)
    strong = (n_x**2 + n_z**2).argmax(-1)[..., None]
    n_x = np.take_along_axis(n_x, strong, -1)[..., 0]
    n_z = np.take_along_axis(n_z, strong, -1)[..., 0]
    # t = (sin phi, cos phi) on (X, Z) orthogonal to (n_x, n_z): t ~ (n_z, -n_x)
    return np.arctan2(n_z, -n_x)


def _epipolar_terms(theta: np.ndarray, phi: np.ndarray, fa: np.ndarray,
                    fb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For K hypotheses (``theta``, ``phi`` (K,)) and M matches (``fa``, ``fb`` (M, 3)), in closed form:
    the epipolar residual ``f_A . (t x g)`` with ``g = R_y(theta) f_B`` and ``t = (sin phi, 0, cos phi)``,
    and ``t . g`` and ``t . f_A``, each (K, M). Every term is a sum of products of a hypothesis's sines
    and cosines with a match's coordinates (``alpha = phi - theta``): ``t . g = x_B sin alpha + z_B cos
    alpha``, and so on, instead of (K, M, 3) arrays."""
    xa, ya, za = fa[:, 0], fa[:, 1], fa[:, 2]
    xb, yb, zb = fb[:, 0], fb[:, 1], fb[:, 2]
    s, c = np.sin(phi)[:, None], np.cos(phi)[:, None]
    alpha = phi - theta
    sa, ca = np.sin(alpha)[:, None], np.cos(alpha)[:, None]
    residual = s * (yb * za) - c * (yb * xa) + ca * (ya * xb) - sa * (ya * zb)
    return residual, sa * xb + ca * zb, s * xa + c * za


def _errors_from_terms(residual: np.ndarray, t_g: np.ndarray, t_a: np.ndarray, fa: np.ndarray,
                       fb: np.ndarray) -> np.ndarray:
    """The angular epipolar errors of :func:`epipolar_errors` from :func:`_epipolar_terms`: the two great
    circles' normals are ``t x g`` and ``t x f_A``, of squared lengths ``|f_B|^2 - (t . g)^2`` and
    ``|f_A|^2 - (t . f_A)^2``."""
    n_b = np.sqrt(np.maximum(np.einsum("ij,ij->i", fb, fb) - t_g**2, 0.0))
    n_a = np.sqrt(np.maximum(np.einsum("ij,ij->i", fa, fa) - t_a**2, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        err = np.abs(residual) / np.minimum(n_b, n_a)
    return np.where(np.isfinite(err), err, np.pi)


def epipolar_errors(theta: np.ndarray, phi: np.ndarray, fa: np.ndarray, fb: np.ndarray) -> np.ndarray:
    """Symmetric angular epipolar error (radians, as the sine) of M matches under K hypotheses.

    Args:
        theta, phi: (K,) hypotheses; fa, fb: (M, 3) unit bearings.
    Returns:
        (K, M): the larger of the angular distances of f_A from B's epipolar great circle in A and of f_B
        from A's in B: ``|f_A^T E f_B|`` over the length of ``E f_B`` or of ``E^T f_A``
        (:func:`essential_matrix`), computed in closed form.
    """
    theta, phi = np.asarray(theta, np.float64).reshape(-1), np.asarray(phi, np.float64).reshape(-1)
    return _errors_from_terms(*_epipolar_terms(theta, phi, fa, fb), fa, fb)


def triangulate(
    theta: np.ndarray, phi: np.ndarray, fa: np.ndarray, fb: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Midpoint triangulation with a unit baseline: lam_a f_A ~ lam_b R f_B + t, |t| = 1.

    Args:
        theta, phi: (...,) hypotheses broadcasting against the matches' leading axes; fa, fb: (..., 3).
    Returns:
        lam_a, lam_b: distances along each ray (unit-baseline units), and the parallax ``1 - cos^2`` of the
        angle between the two rays in A's frame (0 for parallel rays, whose depths are meaningless).
    """
    g = rotate_y(fb, theta)
    t = direction_from_angle(phi)
    b = (fa * g).sum(-1)
    d = (fa * t).sum(-1)
    e = (g * t).sum(-1)
    det = 1.0 - b * b
    safe = np.where(det > 1e-12, det, 1.0)
    lam_a = (d - b * e) / safe
    lam_b = (b * d - e) / safe
    return lam_a, lam_b, det


def cheirality_ok(theta: np.ndarray, phi: np.ndarray, fa: np.ndarray, fb: np.ndarray,
                  min_parallax: float = 1e-6) -> np.ndarray:
    """True where the triangulated point lies in front of both cameras (or the rays are near parallel)."""
    lam_a, lam_b, det = triangulate(theta, phi, fa, fb)
    return ((lam_a > 0) & (lam_b > 0)) | (det < min_parallax)


@dataclass(frozen=True)
class UprightFit:
    """A robust upright relative pose.

    Attributes:
        theta: rotation (radians) of a_from_b.
        phi: longitude (radians) of B's centre in A's frame; translation = (sin phi, 0, cos phi) * scale.
        inliers: (M,) bool mask of matches that fit (epipolar error and cheirality).
        errors: (M,) epipolar errors (radians) under the final pose.
    """

    theta: float
    phi: float
    inliers: np.ndarray
    errors: np.ndarray

    @property
    def n_inliers(self) -> int:
        return int(self.inliers.sum())


def fit_in_front(theta: np.ndarray, phi: np.ndarray, fa: np.ndarray, fb: np.ndarray,
                 min_parallax: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """For K hypotheses (``theta``, ``phi`` (K,); ``theta`` one value for all K where it is one rotation's
    search) and M matches: the angular epipolar errors of
    :func:`epipolar_errors` and whether each triangulated point lies in front of both cameras (the
    cheirality of :func:`cheirality_ok`, rays nearer parallel than ``min_parallax`` passing; none with 0), each (K, M),
    from the same closed-form terms (:func:`_epipolar_terms`)."""
    phi = np.asarray(phi, np.float64).reshape(-1)
    theta = np.asarray(theta, np.float64)
    theta = theta.reshape(()) if theta.size == 1 else theta.reshape(-1)  # one rotation: f_A . g once
    residual, t_g, t_a = _epipolar_terms(theta, phi, fa, fb)
    err = _errors_from_terms(residual, t_g, t_a, fa, fb)
    c, s = (np.cos(theta), np.sin(theta)) if theta.ndim == 0 else (np.cos(theta)[:, None], np.sin(theta)[:, None])
    b = c * (fa[:, 0] * fb[:, 0] + fa[:, 2] * fb[:, 2]) + s * (fa[:, 0] * fb[:, 2] - fa[:, 2] * fb[:, 0]) \
        + fa[:, 1] * fb[:, 1]  # f_A . g: (K, M), or (M,) for one rotation
    det = 1.0 - b * b
    # triangulate's two depths are these divided by a positive number (det, or 1 where det is near 0): only
    # their signs matter here.
    front = (t_a - b * t_g > 0) & (b * t_a - t_g > 0)
    if min_parallax > 0:  # 0: no ray passes, not even where rounding makes det of parallel rays negative
        front = front | (det < min_parallax)
    return err, front


def _score(theta: np.ndarray, phi: np.ndarray, fa: np.ndarray, fb: np.ndarray,
           threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """MSAC cost (K,) and inlier masks (K, M); matches behind a camera count as outliers."""
    err, front = fit_in_front(theta, phi, fa, fb)
    inl = (err < threshold) & front
    cost = np.where(inl, err**2, threshold**2).sum(1)
    return cost, inl


def refine_upright(theta: float, phi: float, fa: np.ndarray, fb: np.ndarray,
                   iterations: int = 10) -> tuple[float, float]:
    """Levenberg-Marquardt on (theta, phi) minimising the signed epipolar residuals of the given matches.

    Residuals per match: f_A . E f_B / |E f_B| and f_A . E f_B / |E^T f_A| (signed angular errors in the
    two views); the Jacobian is by central differences (two parameters).
    """
    def residuals(x: np.ndarray) -> np.ndarray:
        e = essential_matrix(x[0], x[1])
        efb = fb @ e.T
        eta = fa @ e
        num = (efb * fa).sum(-1)
        n1 = np.maximum(np.linalg.norm(efb, axis=-1), 1e-12)
        n2 = np.maximum(np.linalg.norm(eta, axis=-1), 1e-12)
        return np.concatenate([num / n1, num / n2])

    x = np.array([theta, phi], dtype=np.float64)
    r = residuals(x)
    lam = 1e-3
    h = 1e-7
    for _ in range(iterations):
        jac = np.stack([(residuals(x + h * d) - residuals(x - h * d)) / (2 * h) for d in np.eye(2)], -1)
        jtj, jtr = jac.T @ jac, jac.T @ r
        improved = False
        for _ in range(8):
            step = np.linalg.solve(jtj + lam * np.diag(np.diag(jtj) + 1e-12), -jtr)
            r_new = residuals(x + step)
            if r_new @ r_new < r @ r:
                x, r, lam, improved = x + step, r_new, lam * 0.3, True
                break
            lam *= 10.0
        if not improved or np.abs(step).max() < 1e-12:
            break
    return float(x[0]), float(x[1])


def ransac_upright(
    fa: np.ndarray,
    fb: np.ndarray,
    threshold: float,
    hypotheses: int = 256,
    seed: int = 0,
    refits: int = 3,
    chunk: int = 256,
) -> UprightFit:
    """Robust upright relative pose (rotation and translation direction) from bearing matches.

    Draws ``hypotheses`` random pairs of matches, solves each with :func:`solve_two_point` (two
    rotations, each with both translation signs), scores all at once (MSAC on :func:`epipolar_errors`,
    matches behind a camera count as outliers), then alternates inlier selection and
    :func:`refine_upright`.

    Args:
        fa, fb: (M, 3) unit bearings of matched points in A's and B's camera frames, M >= 2.
        threshold: inlier threshold on the angular epipolar error, radians.
        hypotheses: number of 2-match samples.
        seed: random seed; the result is deterministic for a given seed.
        refits: rounds of inlier re-selection and refinement.
        chunk: hypotheses scored per batch (memory: about 8 * chunk * M * 3 floats).
    Raises:
        GeometryError: fewer than two matches, or bearings of the wrong shape.
    """
    fa = np.asarray(fa, dtype=np.float64)
    fb = np.asarray(fb, dtype=np.float64)
    if fa.ndim != 2 or fa.shape[1] != 3 or fa.shape != fb.shape:
        raise GeometryError(f"bearings must be two (M, 3) arrays of one shape, got {fa.shape} and {fb.shape}")
    m = len(fa)
    if m < 2:
        raise GeometryError(f"an upright relative pose needs at least 2 matches, got {m}")
    fa = fa / np.linalg.norm(fa, axis=1, keepdims=True)
    fb = fb / np.linalg.norm(fb, axis=1, keepdims=True)

    rng = np.random.default_rng(seed)
    i = rng.integers(0, m, hypotheses)
    j = (i + rng.integers(1, m, hypotheses)) % m  # j != i
    sa, sb = np.stack([fa[i], fa[j]], 1), np.stack([fb[i], fb[j]], 1)
    theta, valid = solve_two_point(sa, sb)
    phi = translation_for_rotation(theta, sa, sb)
    theta = np.concatenate([theta, theta], 1)[np.concatenate([valid, valid], 1)]
    phi = np.concatenate([phi, phi + np.pi], 1)[np.concatenate([valid, valid], 1)]
    if len(theta) == 0:
        return UprightFit(0.0, 0.0, np.zeros(m, bool), np.full(m, np.pi))

    best_cost, best = np.inf, 0
    for start in range(0, len(theta), chunk):
        cost, _ = _score(theta[start:start + chunk], phi[start:start + chunk], fa, fb, threshold)
        k = int(np.argmin(cost))
        if cost[k] < best_cost:
            best_cost, best = float(cost[k]), start + k
    th, ph = float(theta[best]), float(phi[best])
    _, inl = _score(np.array([th]), np.array([ph]), fa, fb, threshold)
    inl = inl[0]
    for _ in range(refits):
        if inl.sum() < 2:
            break
        th, ph = refine_upright(th, ph, fa[inl], fb[inl])
        _, new = _score(np.array([th]), np.array([ph]), fa, fb, threshold)
        if np.array_equal(new[0], inl):
            break
        inl = new[0]
    err = epipolar_errors(np.array([th]), np.array([ph]), fa, fb)[0]
    return UprightFit(float(np.angle(np.exp(1j * th))), float(np.angle(np.exp(1j * ph))), inl, err)


__all__ = [
    "rotate_y",
    "direction_from_angle",
    "essential_matrix",
    "solve_two_point",
    "translation_for_rotation",
    "epipolar_errors",
    "triangulate",
    "cheirality_ok",
    "fit_in_front",
    "UprightFit",
    "refine_upright",
    "ransac_upright",
]

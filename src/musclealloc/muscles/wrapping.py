"""Muscle paths over wrap cylinders (OpenSim's ``WrapCylinder``), vectorised over frames.

A cylinder of radius ``R`` lies along the z axis of its own frame, centred on its origin, over
``|z| <= length/2``. A straight path segment from ``P`` to ``S`` (both in that frame, ``(n, 3)``
m, frames first) that the cylinder deflects becomes ``P → T1``, a helix on the surface from
``T1`` to ``T2``, and ``T2 → S``: the shortest such path (a geodesic), found in closed form.
Unrolled, the cylinder and the two planes tangent to it along the tangent lines are one plane,
in which the path is a straight line::

        cross-section (z up out of the page)        unrolled
             T1 ____                                      S
           P  /     \\  arc R θ                           /|
             /   O   \\                                 /  | Δz = z_S − z_P
            |    ·    | T2 —— S                      /    |
                                                   P ----- D = ℓ_P + R θ + ℓ_S

with ``ℓ_P = sqrt(|P_xy|² − R²)`` (the tangent segment's length in the cross-section),
``ℓ_S`` alike, ``θ`` the arc between the tangent points: the segment's length is
``sqrt(D² + Δz²)``, and the tangent points sit at heights ``z_P + Δz ℓ_P / D`` and
``z_P + Δz (ℓ_P + R θ) / D``.

When a segment wraps, and which way round, follows OpenSim's rules (``WrapCylinder::wrapLine``;
read there, written anew here):

- no wrap if ``P`` or ``S`` lies inside the (infinite) cylinder;
- ``quadrant = all``: the segment wraps only if the straight line passes within ``R`` of the
  axis between ``P`` and ``S`` (a *mandatory* wrap), the short way round;
- a quadrant ``±x`` / ``±y`` (``±z``) makes only that side of the cylinder a wrapping surface:
  with ``P`` or ``S`` on that side, the segment wraps if the straight line cuts the cylinder
  (mandatory) or if it crosses the plane ``x = 0`` (``y = 0``) with its closest approach to the
  axis on the other side; with neither on that side it always wraps (round the active side).
  Which way round: the tangent points on the active side decide (OpenSim's table of the four
  candidates, :func:`_constrained_direction`);
- no wrap if both tangent points lie beyond the cylinder's length.

OpenSim's own tangent points differ from the geodesic's when ``P`` and ``S`` are at different
heights along the axis: with one wrap object on a path (and no visualiser) it takes their height
from a plane through ``P``, ``S`` and an apex point, without its iterative correction, so its
lengths exceed the geodesic's by a second-order amount (measured in ``tests/test_wrapping.py``).
At equal heights both are the same circle problem.

The length's derivative with respect to any motion is that of the straight segments with the
tangent points held fixed on the cylinder's body (the path is shortest over the tangent points,
so moving them changes the length only to second order): ``dL = e1 · (dT1 − dP) + e2 · (dS −
dT2)``, with ``e1 = (T1 − P)/|T1 − P|`` and ``e2 = (S − T2)/|S − T2|``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fccf.bodies.osim import body_fixed_xyz

__all__ = ["WrapCylinder", "CylinderWrap", "quadrant", "wrap_cylinder", "body_fixed_xyz"]

_TWO_PI = 2.0 * np.pi


def quadrant(text: str | None) -> tuple[int, int]:
    """OpenSim's quadrant name as ``(axis, sign)``: ``"all"`` (or none) ``(-1, 0)``, ``"+x"``
    / ``"x"`` ``(0, 1)``, ``"-y"`` ``(1, -1)``, ... (case-insensitive).

    Args:
        text: the wrap object's ``<quadrant>`` (None: all).

    Raises:
        ValueError: an unknown name.
    """
    t = (text or "all").strip().lower()
    if t in ("all", "unassigned"):
        return -1, 0
    sign = -1 if t.startswith("-") else 1
    name = t.lstrip("+-")
    if name not in ("x", "y", "z") or len(t) - len(name) > 1:
        raise ValueError(f"quadrant {text!r} is none of all, x, +x, -x, y, +y, -y, z, +z, -z")
    return "xyz".index(name), sign


@dataclass(frozen=True)
class WrapCylinder:
    """A wrap cylinder: its OpenSim ``name``, the ``body`` it is fixed to (its frame: origin
    ``translation (3,)`` m and ``rotation (3, 3)`` in the body frame), ``radius`` and ``length``
    (m), and its active side ``axis`` (0, 1, 2; −1 for all) and ``sign`` (±1; 0 for all)."""

    name: str
    body: str
    translation: tuple[float, float, float]
    rotation: tuple[tuple[float, float, float], ...]
    radius: float
    length: float
    axis: int = -1
    sign: int = 0


@dataclass(frozen=True)
class CylinderWrap:
    """The wrap of one segment per frame (arrays frames first; values where ``wraps`` only):
    ``wraps (n,)``, ``mandatory (n,)`` (the straight line cut the cylinder), ``length (n,)`` m
    of ``P → T1 → (helix) → T2 → S``, the tangent points ``t1``, ``t2 (n, 3)`` and the unit
    directions ``e1 = (T1 − P)/|T1 − P|``, ``e2 = (S − T2)/|S − T2|`` ``(n, 3)``, all in the
    cylinder's frame."""

    wraps: np.ndarray
    mandatory: np.ndarray
    length: np.ndarray
    t1: np.ndarray
    t2: np.ndarray
    e1: np.ndarray
    e2: np.ndarray


def _sign(x: np.ndarray) -> np.ndarray:
    """OpenSim's ``DSIGN``: 1 for ``x >= 0``, else −1 (NaN: −1)."""
    return np.where(x >= 0.0, 1, -1)


def _constrained_direction(cand: np.ndarray, sign: int, axis: int, alpha: np.ndarray,
                           beta: np.ndarray) -> np.ndarray:
    """Counter-clockwise (True) or clockwise about +z, for a cylinder active on one side.

    ``cand (4, n, 3)``: the tangent points ``T1`` of the counter-clockwise and the clockwise
    path, then ``T2`` of the clockwise and the counter-clockwise one (OpenSim's ``r1a, r1b,
    r2a, r2b``); ``alpha``, ``beta``: the angles between the two paths' tangent points' radii.
    The first tangent point on the active side chooses; if both ``T1`` are, the clockwise
    ``T2`` decides; if neither ``T1`` is, the first ``T2`` that is; if none is, the wider pair
    of radii (``alpha > beta``: counter-clockwise)."""
    on = _sign(cand[:, :, axis]) == sign  # (4, n)
    r1a, r1b, r2a, r2b = on
    return np.where(r1a & r1b, ~r2a,
                    np.where(r1a, True,
                             np.where(r1b, False,
                                      np.where(r2a, False,
                                               np.where(r2b, True, alpha > beta)))))


def wrap_cylinder(p: np.ndarray, s: np.ndarray, cyl: WrapCylinder) -> CylinderWrap:
    """The wrap of segments over a cylinder (see the module docstring).

    Args:
        p: ``(n, 3)`` the segments' first ends, m, in the cylinder's frame.
        s: ``(n, 3)`` their other ends.
        cyl: the cylinder.

    A segment from (−0.2, 0.05) to (0.2, 0.05) cuts a cylinder of radius 0.1 at the origin
    above its axis, so it wraps over the top: two tangent lines ``ℓ = sqrt(|P|² − R²)`` and the
    arc between the tangent points, ``R (π − 2 atan(0.05/0.2) − 2 acos(R/|P|))``:

    >>> import numpy as np
    >>> eye = ((1, 0, 0), (0, 1, 0), (0, 0, 1))
    >>> w = wrap_cylinder(np.array([[-0.2, 0.05, 0.0]]), np.array([[0.2, 0.05, 0.0]]),
    ...                   WrapCylinder("c", "ground", (0, 0, 0), eye, 0.1, 1.0))
    >>> bool(w.mandatory[0]), round(float(w.length[0]), 9)
    (True, 0.412848324)
    >>> ell = np.sqrt(0.2**2 + 0.05**2 - 0.1**2)
    >>> arc = 0.1 * (np.pi - 2 * np.arctan2(0.05, 0.2) - 2 * np.arccos(0.1 / np.hypot(0.2, 0.05)))
    >>> round(float(2 * ell + arc), 9)
    0.412848324
    """
    p = np.asarray(p, float)
    s = np.asarray(s, float)
    r = float(cyl.radius)
    n = p.shape[0]
    rp = np.hypot(p[:, 0], p[:, 1])
    rs = np.hypot(s[:, 0], s[:, 1])
    outside = (rp * rp >= r * r) & (rs * rs >= r * r)
    d = s - p
    dxy2 = d[:, 0] ** 2 + d[:, 1] ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        # the point of the line p + t d closest to the axis (t along p → s)
        t = np.where(dxy2 > 0.0, -(p[:, 0] * d[:, 0] + p[:, 1] * d[:, 1]) / dxy2, np.nan)
    near = p + t[:, None] * d
    cuts = (near[:, 0] ** 2 + near[:, 1] ** 2 < r * r) & (t > 0.0) & (t < 1.0)
    # the tangent points in the cross-section: angles φ ± β (cos β = R/|P_xy|)
    rr = np.where(outside, 1.0, 0.0)  # (inside: no wrap; finite numbers meanwhile)
    bp = np.arccos(np.clip(r / np.where(outside, rp, 1.0), -1.0, 1.0)) * rr
    bs = np.arccos(np.clip(r / np.where(outside, rs, 1.0), -1.0, 1.0)) * rr
    fp = np.arctan2(p[:, 1], p[:, 0])
    fs = np.arctan2(s[:, 1], s[:, 0])
    # counter-clockwise about +z from P: T1 at φ_P + β_P, T2 at φ_S − β_S; clockwise: mirrored
    a1_ccw, a2_ccw = fp + bp, fs - bs
    a1_cw, a2_cw = fp - bp, fs + bs
    arc_ccw = np.mod(a2_ccw - a1_ccw, _TWO_PI)
    arc_cw = np.mod(a1_cw - a2_cw, _TWO_PI)
    if cyl.sign == 0:
        wraps = cuts
        mandatory = cuts
        ccw = arc_ccw <= arc_cw  # the short way round
    else:
        k, sg = cyl.axis, cyl.sign
        ps, ss, ns = _sign(p[:, k]), _sign(s[:, k]), _sign(near[:, k])
        either = (ps == sg) | (ss == sg)
        wraps = np.where(either, cuts | ((ps != ss) & (ns != sg)), True)
        mandatory = either & cuts  # (with neither end on the active side: a wrap, not mandatory)
        ang = np.stack([a1_ccw, a1_cw, a2_cw, a2_ccw])  # (4, n)
        cand = np.zeros((4, n, 3))
        cand[..., 0], cand[..., 1] = r * np.cos(ang), r * np.sin(ang)
        # the heights of the candidates: OpenSim looks at their side only (z for a z quadrant:
        # the end points' own heights, which the tangent points of a near-axial path share)
        cand[:2, :, 2] = p[:, 2]
        cand[2:, :, 2] = s[:, 2]
        alpha = np.abs(np.mod(a2_ccw - a1_ccw + np.pi, _TWO_PI) - np.pi)
        beta = np.abs(np.mod(a2_cw - a1_cw + np.pi, _TWO_PI) - np.pi)
        ccw = _constrained_direction(cand, sg, k, alpha, beta)
    wraps = wraps & outside
    a1 = np.where(ccw, a1_ccw, a1_cw)
    a2 = np.where(ccw, a2_ccw, a2_cw)
    theta = np.where(ccw, arc_ccw, arc_cw)
    lp = np.sqrt(np.maximum(rp * rp - r * r, 0.0))
    ls = np.sqrt(np.maximum(rs * rs - r * r, 0.0))
    flat = lp + r * theta + ls  # D: the unrolled length in the cross-section
    dz = s[:, 2] - p[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        f1 = np.where(flat > 0.0, lp / flat, 0.0)
        f2 = np.where(flat > 0.0, (lp + r * theta) / flat, 0.0)
    t1 = np.stack([r * np.cos(a1), r * np.sin(a1), p[:, 2] + dz * f1], -1)
    t2 = np.stack([r * np.cos(a2), r * np.sin(a2), p[:, 2] + dz * f2], -1)
    half = 0.5 * float(cyl.length)
    wraps &= ~((np.abs(t1[:, 2]) > half) & (np.abs(t2[:, 2]) > half))
    length = np.sqrt(flat * flat + dz * dz)
    v1, v2 = t1 - p, s - t2
    n1 = np.linalg.norm(v1, axis=1)
    n2 = np.linalg.norm(v2, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        e1 = np.where(n1[:, None] > 0, v1 / n1[:, None], 0.0)
        e2 = np.where(n2[:, None] > 0, v2 / n2[:, None], 0.0)
    return CylinderWrap(wraps=wraps, mandatory=wraps & mandatory, length=length, t1=t1, t2=t2,
                        e1=e1, e2=e2)

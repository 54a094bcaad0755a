"""Hill-type musculotendon unit (MTU) with a rigid tendon.

Model (method paper, Eq. 1: F^m = F^m_CE + F^m_PE, forces along the tendon)::

    F_mtu = F0 · (a · f_L(l̃) · f_V(ṽ) + f_PE(l̃)) · cos α
          = a · f_ce_available + f_passive

with activation a ∈ [0, 1], F0 the maximum isometric force, l̃ = l_m/l_o, ṽ = v_m/(v_max l_o)
(negative = shortening) and the curves f_L, f_V, f_PE of a
:class:`musclealloc.muscles.curves.CurveSet` (default Thelen 2003). The force is affine in a, which
is what makes the allocation problem linear in the activations (paper, Eq. 10: g = g_PE + ĝ_CE a).

Rigid-tendon kinematics with constant-thickness pennation
-----------------------------------------------------------
The fibres keep their thickness (the muscle "height"): ``l_m sin α = h = l_o sin α_o``. The tendon
is rigid at its slack length: ``l_mt = l_ts + l_m cos α``. Hence, with ``x = l_mt − l_ts``::

    l_m cos α = x,   l_m sin α = h   ⇒   l_m = sqrt(x² + h²),   cos α = x / l_m.

Differentiating ``l_m² = x² + h²`` in time (h and l_ts constant, so ẋ = v_mt)::

    2 l_m v_m = 2 x v_mt   ⇒   v_m = v_mt · x / l_m = v_mt cos α.

Check: x = l_o cos α_o gives l_m = l_o sqrt(cos²α_o + sin²α_o) = l_o and α = α_o.

Degenerate case: x = l_mt − l_ts ≤ 0 (the tendon alone is at least as long as the whole MTU) has no
physical rigid-tendon solution; the MTU is slack. By default (``on_slack="raise"``)
:func:`mtu_forces` raises :class:`~musclealloc.exceptions.MuscleError` naming the muscle and the
frames. With ``on_slack="zero"`` those frames are returned with x clamped to 0 — fibres at their
minimum length l_m = h, perpendicular to the tendon (cos α = 0), v_m = 0 — so both force terms are
exactly 0, and they are flagged in :attr:`MTUState.slack`. With α_o = 0 (h = 0) the clamped fibre
length is 0 and l̃ = 0.

Shapes and units
----------------
One muscle: ``l_mt, v_mt: (n_frames,)`` (any shape; broadcast together), results of that shape.
Several muscles (a sequence of :class:`MuscleParameters`): ``l_mt, v_mt: (n_frames, n_muscles)``,
muscles on the last axis. Lengths m, velocities m/s (v_mt > 0 lengthening), forces N, angles rad.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from musclealloc.exceptions import MuscleError
from musclealloc.muscles.curves import THELEN2003, CurveSet

__all__ = [
    "MuscleParameters",
    "MTUState",
    "rigid_tendon_kinematics",
    "mtu_forces",
]


@dataclass(frozen=True)
class MuscleParameters:
    """Architecture of one musculotendon unit.

    Attributes:
        name: muscle name (non-empty), e.g. ``"soleus_r"``.
        max_isometric_force: F0, N, > 0.
        optimal_fiber_length: l_o, m, > 0.
        tendon_slack_length: l_ts, m, ≥ 0.
        pennation_at_optimal: α_o, rad, in [0, π/2).
        max_contraction_velocity: v_max in optimal fibre lengths per second, > 0 (default 10).

    Invalid values raise :class:`~musclealloc.exceptions.MuscleError` naming the muscle and field.
    """

    name: str
    max_isometric_force: float
    optimal_fiber_length: float
    tendon_slack_length: float
    pennation_at_optimal: float
    max_contraction_velocity: float = 10.0

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise MuscleError(f"muscle name must be a non-empty string, got {self.name!r}")
        checks = (
            ("max_isometric_force", "N", lambda v: v > 0, "> 0"),
            ("optimal_fiber_length", "m", lambda v: v > 0, "> 0"),
            ("tendon_slack_length", "m", lambda v: v >= 0, ">= 0"),
            ("pennation_at_optimal", "rad", lambda v: 0 <= v < math.pi / 2, "in [0, pi/2)"),
            ("max_contraction_velocity", "l_o/s", lambda v: v > 0, "> 0"),
        )
        for field_name, unit, ok, rule in checks:
            raw = getattr(self, field_name)
            try:
                if isinstance(raw, bool):
                    raise TypeError
                value = float(raw)
            except (TypeError, ValueError):
                raise MuscleError(
                    f"muscle {self.name!r}: field {field_name!r} must be a number ({unit}), "
                    f"got {raw!r}"
                ) from None
            if not math.isfinite(value) or not ok(value):
                raise MuscleError(
                    f"muscle {self.name!r}: field {field_name!r} must be finite and {rule} "
                    f"({unit}), got {value!r}"
                )
            object.__setattr__(self, field_name, value)

    @property
    def fiber_thickness(self) -> float:
        """h = l_o sin α_o (m), the constant "height" of the pennated fibres."""
        return self.optimal_fiber_length * math.sin(self.pennation_at_optimal)

    @property
    def max_velocity(self) -> float:
        """v_max · l_o in m/s."""
        return self.max_contraction_velocity * self.optimal_fiber_length


@dataclass(frozen=True)
class MTUState:
    """Muscle state and force capacity over frames (arrays shaped like ``l_mt``).

    Attributes:
        muscles: muscle names (one, or one per column).
        fiber_length: l_m (m).
        fiber_velocity: v_m (m/s, negative = shortening).
        lm_norm: l̃ = l_m / l_o.
        vm_norm: ṽ = v_m / (v_max l_o).
        cos_alpha: cos of the pennation angle.
        f_ce_available: F0 f_L(l̃) f_V(ṽ) cos α (N), the contractile force at a = 1.
        f_passive: F0 f_PE(l̃) cos α (N).
        slack: True where l_mt ≤ l_ts was clamped (``on_slack="zero"``); forces are 0 there.
    """

    muscles: tuple[str, ...]
    fiber_length: np.ndarray
    fiber_velocity: np.ndarray
    lm_norm: np.ndarray
    vm_norm: np.ndarray
    cos_alpha: np.ndarray
    f_ce_available: np.ndarray
    f_passive: np.ndarray
    slack: np.ndarray

    def force(self, a: ArrayLike) -> np.ndarray:
        """MTU force (N) at activation ``a`` (broadcast against the state): a·f_ce + f_passive."""
        return np.asarray(a, dtype=float) * self.f_ce_available + self.f_passive

    @property
    def strength(self) -> np.ndarray:
        """Force at full activation (N): f_ce_available + f_passive."""
        return self.f_ce_available + self.f_passive


def _as_param_arrays(
    params: MuscleParameters | Sequence[MuscleParameters],
) -> tuple[tuple[str, ...], dict[str, np.ndarray | float], bool]:
    if isinstance(params, MuscleParameters):
        p = params
        values: dict[str, np.ndarray | float] = {
            "F0": p.max_isometric_force,
            "lo": p.optimal_fiber_length,
            "lts": p.tendon_slack_length,
            "h": p.fiber_thickness,
            "vmax": p.max_velocity,
        }
        return (p.name,), values, True
    plist = list(params)
    if not plist:
        raise MuscleError("mtu_forces: empty sequence of muscle parameters")
    for p in plist:
        if not isinstance(p, MuscleParameters):
            raise MuscleError(f"mtu_forces: expected MuscleParameters, got {type(p).__name__}")
    values = {
        "F0": np.array([p.max_isometric_force for p in plist]),
        "lo": np.array([p.optimal_fiber_length for p in plist]),
        "lts": np.array([p.tendon_slack_length for p in plist]),
        "h": np.array([p.fiber_thickness for p in plist]),
        "vmax": np.array([p.max_velocity for p in plist]),
    }
    return tuple(p.name for p in plist), values, False


def _check_array(label: str, names: tuple[str, ...], arr: np.ndarray, single: bool) -> None:
    if not single and (arr.ndim == 0 or arr.shape[-1] != len(names)):
        raise MuscleError(
            f"{label} must have the muscles on its last axis, shape (n_frames, {len(names)}), "
            f"got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(np.atleast_1d(arr)))
        where = ", ".join(str(tuple(int(i) for i in b)) for b in bad[:5])
        who = names[0] if single else ", ".join(sorted({names[int(b[-1])] for b in bad}))
        raise MuscleError(f"muscle {who}: {label} must be finite (non-finite at index {where})")


#: a fibre stretched beyond this many optimal lengths is a warning (:func:`mtu_forces`): its
#: passive force is thousands of F0 (Thelen 2003: 1820 F0 at 2.5), no posture of a joint's range
#: gives it (fibres stay within ~0.5–1.7 l_o); a model or muscle file in other units (a model
#: in mm: lengths 1000 times the fibre's) or points on the wrong bodies do
MAX_FIBER_STRETCH: float = 2.5


def _warn_overstretched(names: tuple[str, ...], lm_norm: np.ndarray, l_mt: np.ndarray,
                        lo: np.ndarray | float, lts: np.ndarray | float) -> None:
    """One warning naming the muscles whose fibre exceeds :data:`MAX_FIBER_STRETCH` optimal
    lengths, with the largest stretch, its MTU length and the muscle's l_o + l_ts (``lm_norm``,
    ``l_mt``: ``(n_frames,)`` for one muscle, ``(n_frames, n_muscles)`` for several)."""
    n_m = len(names)
    if n_m == 0:  # (a model without muscles: reserves only)
        return
    stretch = np.atleast_1d(lm_norm).reshape(-1, n_m)
    over = stretch > MAX_FIBER_STRETCH
    if not over.any():
        return
    lmt = np.broadcast_to(np.asarray(l_mt, float), np.shape(lm_norm)).reshape(-1, n_m)
    lo_lts = np.broadcast_to(np.asarray(lo, float) + np.asarray(lts, float), (n_m,))
    parts = []
    for j in np.flatnonzero(over.any(axis=0)):
        k = int(np.argmax(stretch[:, j]))
        parts.append(f"muscle {names[j]!r}: fibre up to {stretch[k, j]:.4g} optimal lengths in "
                     f"{int(over[:, j].sum())} frame(s) (MTU length {lmt[k, j]:.4g} m against "
                     f"l_o + l_ts = {lo_lts[j]:.4g} m)")
    warnings.warn(
        "; ".join(parts) + f" (beyond {MAX_FIBER_STRETCH:g}: a passive force of thousands of F0):"
        " the model or the muscle file in other units (a model in mm?), attachment points on "
        "the wrong bodies, or a posture beyond the muscle's range", UserWarning, stacklevel=3)


def _raise_slack(names: tuple[str, ...], slack: np.ndarray, l_mt: np.ndarray, lts, single: bool):
    parts = []
    cols = [None] if single else range(len(names))
    for j in cols:
        mask = slack if j is None else slack[..., j]
        if not np.any(mask):
            continue
        name = names[0] if j is None else names[j]
        lmt_j = l_mt if j is None else l_mt[..., j]
        lts_j = float(lts if j is None else lts[j])
        frames = np.flatnonzero(np.atleast_1d(mask)) if mask.ndim <= 1 else np.argwhere(mask)
        shown = ", ".join(str(f if np.ndim(f) == 0 else tuple(f)) for f in frames[:10].tolist())
        more = f" (+{len(frames) - 10} more)" if len(frames) > 10 else ""
        parts.append(
            f"muscle {name!r}: field 'tendon_slack_length' ({lts_j:.4g} m) >= MTU length "
            f"(min {float(np.min(np.atleast_1d(lmt_j)[np.atleast_1d(mask)])):.4g} m) at frames "
            f"[{shown}]{more}"
        )
    raise MuscleError(
        "rigid tendon longer than the musculotendon unit (slack MTU): "
        + "; ".join(parts)
        + ". Check the path/scaling, or pass on_slack='zero' to give those frames zero force."
    )


def rigid_tendon_kinematics(
    params: MuscleParameters | Sequence[MuscleParameters],
    l_mt: ArrayLike,
    v_mt: ArrayLike,
    *,
    on_slack: Literal["raise", "zero"] = "raise",
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Fibre length l_m (m), cos α, fibre velocity v_m (m/s) and the slack mask.

    ``l_m = sqrt((l_mt − l_ts)² + (l_o sin α_o)²)``, ``cos α = (l_mt − l_ts)/l_m``,
    ``v_m = v_mt cos α`` (derivation in the module docstring). Shapes as in the module docstring.

    Args:
        params: one :class:`MuscleParameters` (then ``l_mt, v_mt: (n_frames,)``) or a sequence of
            them (then ``(n_frames, n_muscles)``).
        l_mt: musculotendon length, m.
        v_mt: musculotendon lengthening velocity, m/s (broadcast with ``l_mt``).
        on_slack: ``"raise"``: :class:`MuscleError` naming the muscles and frames where
            l_mt ≤ l_ts; ``"zero"``: those entries get l_m = l_o sin α_o, cos α = 0, v_m = 0 and
            are flagged in the mask.

    Returns:
        ``(l_m, cos α, v_m, slack)``, each the shape of ``l_mt``.
    """
    if on_slack not in ("raise", "zero"):
        raise MuscleError(f"on_slack must be 'raise' or 'zero', got {on_slack!r}")
    names, p, single = _as_param_arrays(params)
    l_mt_a = np.asarray(l_mt, dtype=float)
    v_mt_a = np.asarray(v_mt, dtype=float)
    _check_array("l_mt", names, l_mt_a, single)
    _check_array("v_mt", names, v_mt_a, single)
    try:
        l_mt_a, v_mt_a = np.broadcast_arrays(l_mt_a, v_mt_a)
    except ValueError:
        raise MuscleError(
            f"l_mt {l_mt_a.shape} and v_mt {v_mt_a.shape} cannot be broadcast together"
        ) from None
    x = l_mt_a - p["lts"]
    slack = x <= 0.0
    if np.any(slack) and on_slack == "raise":
        _raise_slack(names, slack, l_mt_a, p["lts"], single)
    x = np.where(slack, 0.0, x)
    h = p["h"]
    lm = np.sqrt(x**2 + np.square(h))
    with np.errstate(invalid="ignore", divide="ignore"):
        cos_alpha = np.where(lm > 0.0, x / np.where(lm > 0.0, lm, 1.0), 0.0)
    cos_alpha = np.where(slack, 0.0, cos_alpha)
    vm = v_mt_a * cos_alpha
    return lm, cos_alpha, vm, slack


def mtu_forces(
    params: MuscleParameters | Sequence[MuscleParameters],
    l_mt: ArrayLike,
    v_mt: ArrayLike,
    *,
    curves: CurveSet = THELEN2003,
    on_slack: Literal["raise", "zero"] = "raise",
) -> MTUState:
    """Force capacity of rigid-tendon MTUs over frames.

    Args:
        params: one :class:`MuscleParameters` (then ``l_mt, v_mt: (n_frames,)``) or a sequence of
            them (then ``l_mt, v_mt: (n_frames, n_muscles)``).
        l_mt: musculotendon length (m).
        v_mt: musculotendon lengthening velocity (m/s, > 0 lengthening); 0 for static analyses.
        curves: the normalised curves (:data:`~musclealloc.muscles.curves.THELEN2003` by default).
        on_slack: ``"raise"`` (default) raises :class:`MuscleError` naming the muscle and frames
            where l_mt ≤ l_ts; ``"zero"`` gives those frames zero force and flags them in
            :attr:`MTUState.slack`.

    Returns:
        :class:`MTUState` with ``f_ce_available = F0 f_L f_V cos α`` and
        ``f_passive = F0 f_PE cos α`` (N), so that ``state.force(a)`` is the MTU force.

    Raises:
        MuscleError: a slack MTU with ``on_slack="raise"``, shapes, a curve set that is not one.

    Examples:
        A muscle with F0 = 1000 N, l_o = 0.1 m, l_ts = 0.2 m and α_o = 0, over three frames:
        at l_mt = l_ts + l_o the fibre is at its optimal length (f_L = 1, f_PE = 0), so the full
        capacity is F0 = 1000 N; at l̃ = 1.6 (60 % strain) Thelen's passive force is F0 and
        f_L = exp(−0.36/0.45) = exp(−0.8) = 0.449329; shortening at v_max (ṽ = −1) leaves no
        active force.

        >>> import numpy as np
        >>> from musclealloc.muscles.mtu import MuscleParameters, mtu_forces
        >>> p = MuscleParameters("m", max_isometric_force=1000.0, optimal_fiber_length=0.1,
        ...                      tendon_slack_length=0.2, pennation_at_optimal=0.0)
        >>> l_mt = np.array([0.30, 0.36, 0.30])            # (n_frames,), m
        >>> v_mt = np.array([0.0, 0.0, -p.max_velocity])    # m/s; v_max l_o = 1 m/s
        >>> state = mtu_forces(p, l_mt, v_mt)
        >>> state.f_ce_available.round(6), state.f_passive.round(6)      # N
        (array([1000.      ,  449.328964,    0.      ]), array([   0., 1000.,    0.]))
        >>> state.force(0.5).round(6)                       # a = 0.5: a f_ce + f_passive
        array([ 500.      , 1224.664482,    0.      ])
    """
    if not isinstance(curves, CurveSet):
        raise MuscleError(
            f"curves must provide name, citation, active_force_length, passive_force_length and "
            f"force_velocity, got {type(curves).__name__}"
        )
    names, p, _single = _as_param_arrays(params)
    lm, cos_alpha, vm, slack = rigid_tendon_kinematics(params, l_mt, v_mt, on_slack=on_slack)
    lm_norm = lm / p["lo"]
    _warn_overstretched(names, lm_norm, l_mt, p["lo"], p["lts"])
    vm_norm = vm / p["vmax"]
    f_l = np.asarray(curves.active_force_length(lm_norm), dtype=float)
    f_v = np.asarray(curves.force_velocity(vm_norm), dtype=float)
    f_pe = np.asarray(curves.passive_force_length(lm_norm), dtype=float)
    f_ce = p["F0"] * f_l * f_v * cos_alpha
    f_pas = p["F0"] * f_pe * cos_alpha
    return MTUState(
        muscles=names,
        fiber_length=lm,
        fiber_velocity=vm,
        lm_norm=lm_norm,
        vm_norm=vm_norm,
        cos_alpha=cos_alpha,
        f_ce_available=f_ce,
        f_passive=f_pas,
        slack=slack,
    )

"""From a driven FCCF model and its muscles to the allocation problem, and the gait analysis.

:func:`build_allocation_problem` assembles, for every frame, the linear equations of motion in
``x = {λ; a}`` (method paper Eq. 12)::

    Φ_qᵀ λ − χᵀ a = b,     b = g_ext + g_pe − M q̈,

from a fully driven model (``q, qd, qdd: (n_frames, n_q)`` from kinematic analysis), applied
loads (gravity and e.g. the ground reaction), and the muscles' paths
(:mod:`musclealloc.muscles.paths`): ``χ: (n_frames, n_m, n_q)``, ``g_pe: (n_frames, n_q)``. The
multipliers of the drivers named in ``balanced`` are the ones the muscles must take over
(``|λ*| <= ε``).

:func:`scale_muscles_to_model` scales a generic muscle set to a
:class:`fccf.bodies.human.HumanModel`
(coordinates scaled by the ratio of the model's segment lengths to the generic ones, as the
paper did) and attaches it.

:func:`gait_muscle_problem` takes a gait inverse dynamics
(:func:`fccf.gait.pipeline.gait_inverse_dynamics`)
to the muscles spanning the ankle and their allocation problem; the gait study
(:mod:`musclealloc.studies.gait`) allocates it by every requested criterion × solver.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fccf.engine.loads import GlobalPointForce, generalized_forces
from fccf.engine.model import Model
from musclealloc.allocation.problem import AllocationProblem
from musclealloc.allocation.solution import AllocationResult
from musclealloc.exceptions import AllocationError, MuscleError
from musclealloc.muscles.curves import THELEN2003, CurveSet, get_curve_set
from musclealloc.muscles.paths import (
    MuscleForces,
    MusclePaths,
    attach_muscles,
    muscle_generalized_forces,
)
from musclealloc.muscles.sets import MuscleSet, scale_muscle_set, segment_scale_factors

__all__ = [
    "build_allocation_problem",
    "scale_muscles_to_model",
    "GaitMuscleAnalysis",
    "gait_muscle_problem",
    "analyse_gait",
    "DEFAULT_CRITERIA",
]

DEFAULT_CRITERIA: tuple[str, ...] = ("cubic", "minmax")


def build_allocation_problem(
    model: Model,
    paths: MusclePaths,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    t: np.ndarray,
    *,
    balanced: Sequence[str],
    loads: Sequence[object] = (),
    gravity: bool = True,
    curves: CurveSet | str = THELEN2003,
    on_slack: str = "raise",
) -> tuple[AllocationProblem, MuscleForces]:
    """The allocation problem of every frame and the muscles' forces data.

    ``balanced`` names the angle drivers whose multipliers the muscles must balance (e.g. the
    ankle driver); an unknown or non-scalar driver raises :class:`AllocationError` listing the
    drivers.

    Args:
        model: the fully driven FCCF model.
        paths: the muscles attached to ``model``
            (:func:`~musclealloc.muscles.paths.attach_muscles`).
        q: positions ``(n_frames, n_q)`` (m; unit vectors).
        qd: velocities ``(n_frames, n_q)`` (m/s; 1/s).
        qdd: accelerations ``(n_frames, n_q)`` (m/s²; 1/s²).
        t: times ``(n_frames,)``, s.
        balanced: the balanced angle drivers (above).
        loads: external loads (:mod:`fccf.engine.loads` objects), e.g. the ground reaction.
        gravity: include the model's gravity.
        curves: the muscles' normalised curves, or a curve-set name.
        on_slack: ``"raise"`` or ``"zero"`` for slack MTUs
            (:func:`~musclealloc.muscles.mtu.mtu_forces`).

    Returns:
        The :class:`~musclealloc.allocation.problem.AllocationProblem` (``b = g + g_pe − M q̈``,
        N and N·m) and the muscles' :class:`~musclealloc.muscles.paths.MuscleForces`.
    """
    if isinstance(curves, str):
        curves = get_curve_set(curves)
    q = np.atleast_2d(np.asarray(q, float))
    qd = np.atleast_2d(np.asarray(qd, float))
    qdd = np.atleast_2d(np.asarray(qdd, float))
    t = np.atleast_1d(np.asarray(t, float))
    slices = model.multiplier_slices()
    drivers = [c.name for c in model.drivers]
    angle_drivers = [d for d in drivers if slices[d].stop - slices[d].start == 1]
    idx = []
    for name in balanced:
        if name not in drivers or slices[name].stop - slices[name].start != 1:
            raise AllocationError(
                f"balanced joint {name!r} is not an angle driver of model {model.name!r} "
                f"(angle drivers: {', '.join(angle_drivers)})"
            )
        idx.append(slices[name].start)
    mf = muscle_generalized_forces(paths, q, qd, curves=curves, on_slack=on_slack)
    g_ext = generalized_forces(model, q, t, loads, gravity=gravity)
    b = g_ext + mf.g_pe - qdd * model.mass_diagonal()[None, :]
    jac = model.jacobian(q, t)
    phi_q = [jac.frame(k).tocsr() for k in range(jac.n_frames)]
    problem = AllocationProblem(
        phi_q=phi_q,
        chi=mf.chi,
        b=b,
        f_ce=mf.f_ce,
        f_pe=mf.f_pe,
        f0=np.asarray(mf.f0, float),
        balanced=idx,
        muscle_names=list(mf.names),
        multiplier_names=model.multiplier_names(),
        balanced_names=list(balanced),
        time=t,
    )
    return problem, mf


def scale_muscles_to_model(
    muscle_set: MuscleSet,
    hm: Any,
    *,
    side: str = "r",
    scale_lengths: bool = True,
) -> tuple[MusclePaths, dict[str, float]]:
    """Scale a generic muscle set to the segment lengths of a :class:`fccf.bodies.human.HumanModel`
    (thigh: hip–knee, leg: knee–ankle, foot: heel–toe) and attach it to ``hm.model``.

    Path points are scaled per segment as in the method paper. With ``scale_lengths=True``
    (default) the optimal fibre and tendon slack lengths are scaled by the leg factor too: the
    paper did not, and names the resulting inconsistency (tendons longer than their shortened
    paths) as its main limitation; pass ``False`` to reproduce it.

    Returns the paths and the scale factors used.

    Args:
        muscle_set: the generic set.
        hm: the human model (its points ``hip``, ``knee``, ``ankle``, ``heel``, ``toe``).
        side: ``"r"`` or ``"l"``: the model's bodies ``<segment>_<side>`` carry the muscles.
        scale_lengths: scale l_o and l_ts by the leg factor too (above).
    """
    model = hm.model
    q0 = model.q_from_poses()
    lengths: dict[str, float] = {}
    pairs = {"thigh": ("thigh", "hip", "knee"), "leg": ("leg", "knee", "ankle"),
             "foot": ("foot", "heel", "toe")}
    for seg in muscle_set.segments:
        if seg not in pairs:
            raise MuscleError(f"muscle set {muscle_set.name!r}: cannot measure segment {seg!r}")
        body_seg, a, b = pairs[seg]
        body = f"{body_seg}_{side}"
        try:
            pa = model.point_position(q0, body, a)
            pb = model.point_position(q0, body, b)
        except Exception as exc:  # noqa: BLE001 - re-raised with the muscle-set context
            raise MuscleError(
                f"muscle set {muscle_set.name!r}: model {model.name!r} lacks {body}.{a}/{b} ({exc})"
            ) from None
        lengths[seg] = float(np.linalg.norm(pb - pa))
    scales = segment_scale_factors(muscle_set, lengths)
    scaled = scale_muscle_set(muscle_set, segment_scales=scales, scale_lengths=scale_lengths)
    bodies = {seg: f"{seg}_{side}" for seg in muscle_set.segments}
    return attach_muscles(scaled, model, bodies=bodies), scales


@dataclass
class GaitMuscleAnalysis:
    """Gait inverse dynamics plus muscle allocations per (criterion, solver)."""

    gait: Any
    muscle_names: list[str]
    muscle_groups: dict[str, str]
    muscle_forces: MuscleForces
    problem: AllocationProblem
    allocations: dict[tuple[str, str], AllocationResult] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)
    scales: dict[str, float] = field(default_factory=dict)

    @property
    def time_s(self) -> np.ndarray:
        """Frame times (s), ``(n_frames,)``."""
        return np.asarray(self.problem.time)

    @property
    def stride_pct(self) -> np.ndarray:
        """% stride of each frame, ``(n_frames,)``."""
        return np.asarray(self.gait.stride_pct)[self.settings.get("frames", slice(None))]


def gait_muscle_problem(
    gait: Any,
    muscle_set: MuscleSet,
    *,
    side: str = "r",
    balanced: Sequence[str] = ("ankle",),
    curves: str | CurveSet = "thelen2003",
    frames: str = "stride",
    on_slack: str = "zero",
) -> GaitMuscleAnalysis:
    """The muscles of a gait inverse dynamics (:func:`fccf.gait.pipeline.gait_inverse_dynamics`)
    and the
    allocation problem of its frames (no allocation yet).

    The muscle set is scaled to the leg's segment lengths (:func:`scale_muscles_to_model`);
    ``balanced`` are joint names of the leg model (``ankle`` → the driver ``ankle_<side>``);
    ``frames="stride"`` keeps the frames of the stride (0–100 %), ``"all"`` every frame. The
    ground reaction is applied to the foot as in the inverse dynamics.

    Args:
        gait: the gait inverse dynamics result.
        muscle_set: the generic muscle set.
        side: ``"r"`` or ``"l"``.
        balanced: joints to balance (above).
        curves: the muscles' normalised curves, or a curve-set name.
        on_slack: ``"zero"`` (default: slack MTUs get zero force) or ``"raise"``.
        frames: ``"stride"`` or ``"all"`` (above).
    """
    hm = gait.model
    paths, scales = scale_muscles_to_model(muscle_set, hm, side=side)
    kin = gait.kinematics
    sel = _frame_selection(gait, frames)
    drivers = [_driver_name(hm, j, side) for j in balanced]
    problem, mf = build_allocation_problem(
        hm.model, paths, kin.q[sel], kin.qd[sel], kin.qdd[sel], kin.t[sel],
        balanced=drivers, loads=[_ground_reaction(gait, sel, side)], curves=curves,
        on_slack=on_slack,
    )
    return GaitMuscleAnalysis(
        gait=gait,
        muscle_names=list(mf.names),
        muscle_groups=_groups(muscle_set, mf.names),
        muscle_forces=mf,
        problem=problem,
        settings=dict(balanced=list(balanced), frames=sel),
        scales=scales,
    )


def analyse_gait(**options: Any) -> GaitMuscleAnalysis:
    """The paper's gait analysis (kept for compatibility): :func:`musclealloc.studies.gait.
    analyse_gait`, which runs :class:`musclealloc.studies.GaitStudy`; same keywords.

    Args:
        options: the keywords of :func:`musclealloc.studies.gait.analyse_gait`.
    """
    from musclealloc.studies.gait import (
        analyse_gait as _analyse_gait,  # compatibility alias (layers.md)
    )

    return _analyse_gait(**options)


def _ground_reaction(gait: Any, sel: np.ndarray, side: str) -> GlobalPointForce:
    """The ground reaction on the foot, as applied by the gait inverse dynamics."""
    foot = next(b.name for b in gait.model.model.bodies if b.name.startswith("foot"))
    return GlobalPointForce(
        foot, position=np.asarray(gait.cop)[sel], force=np.asarray(gait.grf)[sel],
        name="ground reaction",
    )


def _groups(mset: MuscleSet, names: Sequence[str]) -> dict[str, str]:
    groups = {}
    for m in mset.muscles:
        groups[m.name] = getattr(m, "muscle_group", None) or ""
    return {n: groups.get(n, "") for n in names}


def _driver_name(hm: Any, joint: str, side: str) -> str:
    if joint in hm.joints:
        return hm.joints[joint].driver
    key = f"{joint}_{side}"
    if key in hm.joints:
        return hm.joints[key].driver
    raise AllocationError(
        f"balanced joint {joint!r} is not a joint of model {hm.model.name!r} "
        f"(joints: {', '.join(hm.joints)})"
    )


def _frame_selection(gait: Any, frames: str) -> np.ndarray:
    n = len(gait.time_s)
    if frames == "all":
        return np.arange(n)
    if frames == "stride":
        pct = np.asarray(gait.stride_pct, float)
        sel = np.nonzero(np.isfinite(pct) & (pct >= 0.0) & (pct <= 100.0))[0]
        if sel.size == 0:
            raise AllocationError("no frame of the trial lies within the stride (0–100 %)")
        return sel
    raise AllocationError(f"frames must be 'stride' or 'all', got {frames!r}")

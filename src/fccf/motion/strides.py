"""Force plates assigned to feet by the centre of pressure, and strides of both legs.

* :func:`plate_contacts`: intervals where a plate's vertical force is at or above a threshold.
* :func:`assign_plates`: each contact goes to the foot whose heel–toe line (markers, projected on
  the floor) is nearest to the centre of pressure over the contact — not to a foot chosen by plate
  number. A contact whose nearest foot changes during it (both feet on the plate) or whose CoP is
  far from both feet is a :class:`~fccf.exceptions.DataError`.
* :func:`heel_strikes_from_markers`: kinematic heel strikes by Zeni et al. (2008): the frames
  where the heel marker is farthest forward of the pelvis (local maxima of
  ``(heel − pelvis)·forward``; Zeni J. A., Richards J. G., Higginson J. S., 2008, *Two simple
  methods for determining gait events during treadmill and overground walking using kinematic
  data*, Gait & Posture 27(4):710-714).
* :func:`heel_strike_offsets`: per foot, each plate heel strike minus the nearest kinematic one:
  the markers' and the plates' clocks agree when these sit at the method's own offset (subject01
  of OpenSim's example: +20 to +30 ms); a GRF out of sync with the markers moves them all.
* :func:`find_strides`: per foot, a stride from each heel strike to the next of the same foot;
  a heel strike is taken from the force plate when a contact assigned to that foot starts within
  ``match_s`` of the kinematic one (or when no markers are given), and the stride is *clean* when
  its stance starts with such a plate contact that ends before the stride does, with that foot on
  no other plate meanwhile.

Conventions: times in s; markers ``(n_frames, 3)`` m in the file's axes with their own times;
the plate's force ``(n_samples, 3)`` N and CoP ``(n_samples, 3)`` m (:class:`~fccf.motion.io.
ForcePlateData`); ``forward``/``up`` name the file axes (OpenSim: ``"X"``, ``"Y"``). Frames and
samples are 0-based.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from fccf.exceptions import DataError
from fccf.motion.io import ForcePlateData

__all__ = [
    "Contact",
    "Stride",
    "plate_contacts",
    "assign_plates",
    "heel_strikes_from_markers",
    "heel_strike_offsets",
    "find_strides",
]

_AXES = ("X", "Y", "Z")


def _axis(spec: str) -> tuple[int, float]:
    sign = -1.0 if spec.strip().startswith("-") else 1.0
    key = spec.strip().lstrip("+-").upper()
    if key not in _AXES:
        raise DataError(f"unknown axis {spec!r}; axes are X, Y, Z")
    return _AXES.index(key), sign


@dataclass(frozen=True)
class Contact:
    """One foot contact on one plate.

    Attributes:
        plate: the plate's column prefix (``""``, ``"1_"``, ...).
        foot: ``"right"`` or ``"left"`` (assigned by the CoP; ``""`` before assignment).
        start, end: first and last loaded sample (0-based, plate samples).
        start_s, end_s: their times.
        starts_inside, ends_inside: the force rises from / falls below the threshold inside the
            record (a contact already loaded at the first sample has ``starts_inside = False``:
            its start is not a heel strike).
        distance_m: foot -> median horizontal distance CoP to that foot's heel–toe line, m.
    """

    plate: str
    foot: str
    start: int
    end: int
    start_s: float
    end_s: float
    starts_inside: bool
    ends_inside: bool
    distance_m: dict[str, float]


@dataclass(frozen=True)
class Stride:
    """A stride of one foot: heel strike to the next heel strike of the same foot.

    Attributes:
        foot: ``"right"`` / ``"left"``.
        start_s, end_s: the two heel strikes, s.
        start_source: ``"plate"`` or ``"markers"``: where the first heel strike came from.
        plate: the plate of the stance that starts the stride (``None`` if none).
        clean: the stance starts with that plate contact, the contact ends before ``end_s`` and
            the foot touches no other plate during it.
        reason: why a stride is not clean (``""`` when it is), e.g. ``"the foot on plates ''
            and '2_' at once"``.
    """

    foot: str
    start_s: float
    end_s: float
    start_source: str
    plate: str | None
    clean: bool
    reason: str = ""

    @property
    def duration_s(self) -> float:
        """Stride time, s."""
        return self.end_s - self.start_s


def plate_contacts(
    plate: ForcePlateData,
    *,
    threshold_n: float = 20.0,
    min_duration_s: float = 0.05,
    up: str = "Y",
) -> list[Contact]:
    """Loaded intervals of one plate: vertical force >= ``threshold_n``.

    Intervals shorter than ``min_duration_s`` are dropped unless they touch the first or last
    sample (a heel strike just before the record ends is kept).

    Args:
        plate: the plate's force ``(n, 3)`` N and CoP ``(n, 3)`` m.
        threshold_n: vertical force of a loaded sample, N.
        min_duration_s: shortest interval kept, s (above).
        up: the plate's axis pointing up, ``"X"``, ``"Y"`` or ``"Z"``, optionally signed
            (``"-Z"``).

    Raises:
        DataError: NaN in the force or (while loaded) the CoP channels, naming plate and samples.
    """
    label = f"{plate.source or 'force plate'} plate {plate.plate!r}"
    bad = np.flatnonzero(~np.isfinite(plate.force).all(axis=1))
    if bad.size:
        raise DataError(
            f"{label}: NaN force in {bad.size} sample(s) (0-based) from {bad[0]} "
            f"(t = {plate.time[bad[0]]:.4f} s)"
        )
    ax, sign = _axis(up)
    loaded = sign * plate.force[:, ax] >= threshold_n
    bad = np.flatnonzero(loaded & ~np.isfinite(plate.cop).all(axis=1))
    if bad.size:
        raise DataError(
            f"{label}: NaN centre of pressure in {bad.size} loaded sample(s) from {bad[0]} "
            f"(t = {plate.time[bad[0]]:.4f} s)"
        )
    edges = np.diff(np.concatenate([[0], loaded.astype(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    out: list[Contact] = []
    n = len(plate.time)
    for s, e in zip(starts, ends, strict=True):
        if plate.time[e] - plate.time[s] < min_duration_s and 0 < s and e < n - 1:
            continue  # a blip inside the record (a contact cut by the record's end is kept)
        out.append(
            Contact(
                plate=plate.plate,
                foot="",
                start=int(s),
                end=int(e),
                start_s=float(plate.time[s]),
                end_s=float(plate.time[e]),
                starts_inside=bool(s > 0),
                ends_inside=bool(e < n - 1),
                distance_m={},
            )
        )
    return out


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance ``(n,)`` from points ``p`` to segments ``a``–``b`` (all ``(n, k)``)."""
    ab = b - a
    denom = np.maximum(np.sum(ab * ab, axis=1), 1e-12)
    t = np.clip(np.sum((p - a) * ab, axis=1) / denom, 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def assign_plates(
    plates: Sequence[ForcePlateData],
    feet: Mapping[str, tuple[np.ndarray, np.ndarray]],
    marker_time: np.ndarray,
    *,
    threshold_n: float = 20.0,
    up: str = "Y",
    max_distance_m: float = 0.10,
    min_duration_s: float = 0.05,
) -> list[Contact]:
    """Contacts of all plates, each assigned to the foot nearest to its centre of pressure.

    Args:
        plates: the plates (:func:`fccf.motion.io.read_grf_mot`).
        feet: ``"right"``/``"left"`` -> ``(heel (n, 3), toe (n, 3))`` marker trajectories, m.
        marker_time: ``(n,)`` s, the markers' times (markers are interpolated to plate times).
        threshold_n: vertical force threshold of a contact, N.
        up: vertical file axis; distances are measured in the plane perpendicular to it.
        max_distance_m: the CoP must lie within this horizontal distance of the assigned foot's
            heel–toe line (median over the contact).
        min_duration_s: shorter loaded intervals are ignored.

    Returns:
        Contacts sorted by start time, ``foot`` and ``distance_m`` filled.

    Raises:
        DataError: NaN channels; a contact with no foot within ``max_distance_m`` (named plate,
            times, distances); a plate touched by both feet in one contact (the nearest foot
            changes during it: each foot nearest, and within ``max_distance_m``, in >= 10 % of the
            loaded samples).
    """
    ax, _ = _axis(up)
    horiz = [i for i in range(3) if i != ax]
    t_m = np.asarray(marker_time, dtype=float)
    out: list[Contact] = []
    for plate in plates:
        label = f"{plate.source or 'force plate'} plate {plate.plate!r}"
        for c in plate_contacts(plate, threshold_n=threshold_n, up=up,
                                min_duration_s=min_duration_s):
            t = plate.time[c.start : c.end + 1]
            cop = plate.cop[c.start : c.end + 1][:, horiz]
            # only the samples the markers see: a contact before the first marker frame (a GRF
            # recorded from earlier on the same clock) had been judged against the feet held
            # at that frame, and refused; one wholly outside the markers is no contact of theirs
            half = 0.5 * (t_m[-1] - t_m[0]) / max(len(t_m) - 1, 1)
            seen = (t >= t_m[0] - half) & (t <= t_m[-1] + half)
            if not seen.any():
                continue
            t, cop = t[seen], cop[seen]
            per_sample: dict[str, np.ndarray] = {}
            for foot, (heel, toe) in feet.items():
                pts = []
                for marker in (heel, toe):
                    m = np.asarray(marker, dtype=float)[:, horiz]
                    pts.append(np.column_stack([np.interp(t, t_m, m[:, k]) for k in range(2)]))
                per_sample[foot] = _segment_distance(cop, pts[0], pts[1])
            names = list(per_sample)
            dist = np.stack([per_sample[f] for f in names], axis=1)  # (k, feet)
            nearest = np.nanargmin(np.where(np.isfinite(dist), dist, np.inf), axis=1)
            near_close = dist[np.arange(len(nearest)), nearest] <= max_distance_m
            share = np.array(
                [np.mean((nearest == k) & near_close) for k in range(len(names))]
            )
            median = {f: float(np.nanmedian(per_sample[f])) for f in names}
            when = f"contact t = {c.start_s:.3f}-{c.end_s:.3f} s"
            if (share >= 0.10).sum() > 1:
                shares = ", ".join(f"{f} {100 * s:.0f} %" for f, s in zip(names, share,
                                                                          strict=True))
                raise DataError(
                    f"{label}: touched by both feet in {when} (nearest foot to the CoP: {shares} "
                    "of the samples); a plate must carry one foot per contact"
                )
            foot = min(median, key=median.get)
            if median[foot] > max_distance_m:
                dists = ", ".join(f"{f} {1e3 * d:.0f} mm" for f, d in median.items())
                raise DataError(
                    f"{label}: no foot within {1e3 * max_distance_m:.0f} mm of the centre of "
                    f"pressure in {when} (median distances: {dists}): the plate's centre of "
                    "pressure in other axes, another origin or another unit than the markers' "
                    "(a plate's own coordinates, x and z swapped), or its columns of another "
                    "plate"
                )
            # a contact loaded from the markers' first sample on (or to their last) may have
            # begun before (or ended after) them: not a heel strike (a toe-off) seen inside the
            # trial (a GRF padded with zeros before the markers had made one at their start)
            dt = 0.5 * (t_m[-1] - t_m[0]) / max(len(t_m) - 1, 1)
            out.append(
                Contact(
                    plate=c.plate, foot=foot, start=c.start, end=c.end, start_s=c.start_s,
                    end_s=c.end_s, starts_inside=c.starts_inside and c.start_s > t_m[0] + dt,
                    ends_inside=c.ends_inside and c.end_s < t_m[-1] - dt,
                    distance_m=median,
                )
            )
    return sorted(out, key=lambda c: c.start_s)


def heel_strikes_from_markers(
    heel: np.ndarray,
    pelvis: np.ndarray,
    time: np.ndarray,
    *,
    forward: str = "X",
    min_separation_s: float = 0.5,
) -> np.ndarray:
    """Heel-strike times (s) by Zeni et al. (2008): local maxima of ``(heel − pelvis)·forward``.

    ``pelvis``: a pelvic reference point per frame (the sacral marker or the mid-ASIS). A maximum
    at the first or last frame is not counted (it may lie outside the record); of maxima closer
    than ``min_separation_s`` the larger is kept. The time of each maximum is refined by the
    parabola through it and its two neighbours.
    """
    ax, sign = _axis(forward)
    d = sign * (np.asarray(heel, dtype=float)[:, ax] - np.asarray(pelvis, dtype=float)[:, ax])
    t = np.asarray(time, dtype=float)
    inner = np.flatnonzero((d[1:-1] > d[:-2]) & (d[1:-1] >= d[2:])) + 1
    inner = inner[np.isfinite(d[inner - 1]) & np.isfinite(d[inner + 1])]
    keep: list[int] = []
    for i in inner[np.argsort(-d[inner])]:
        if all(abs(t[i] - t[j]) >= min_separation_s for j in keep):
            keep.append(int(i))
    keep.sort()
    out = []
    for i in keep:
        y0, y1, y2 = d[i - 1], d[i], d[i + 1]
        curv = y0 - 2 * y1 + y2
        shift = 0.5 * (y0 - y2) / curv if curv != 0 else 0.0
        out.append(t[i] + shift * (t[i + 1] - t[i - 1]) / 2)
    return np.asarray(out, dtype=float)


#: a plate heel strike is paired with a kinematic one of its foot at most this far (s): half a
#: stance at walking speed, so a pair is never of two different steps
HEEL_STRIKE_PAIR_S = 0.3


def heel_strike_offsets(
    contacts: Sequence[Contact],
    kinematic_heel_strikes: Mapping[str, np.ndarray],
    *,
    window_s: float = HEEL_STRIKE_PAIR_S,
) -> dict[str, np.ndarray]:
    """Per foot, ``(k,)`` s: each plate heel strike (a contact assigned to the foot that starts
    inside the trial) minus the nearest kinematic heel strike of that foot, for the pairs at
    most ``window_s`` apart, in time order.

    The two clocks agree when these sit at the kinematic method's own offset (Zeni et al. 2008
    find the heel strike from the heel's farthest-forward position: a few frames before the
    force rises; subject01 of OpenSim's example: +20 to +30 ms); a GRF delayed against the
    markers by ``d`` (an analog delay, a trigger offset) adds ``d`` to every one.

    Args:
        contacts: from :func:`assign_plates`.
        kinematic_heel_strikes: foot -> heel-strike times from the markers
            (:func:`heel_strikes_from_markers`).
        window_s: the largest distance of a pair (s).

    Returns:
        foot -> offsets (s), for each foot of ``kinematic_heel_strikes`` (empty: no pair).
    """
    out: dict[str, np.ndarray] = {}
    for foot, times in kinematic_heel_strikes.items():
        kin = np.asarray(times, dtype=float)
        offsets = []
        for c in sorted((c for c in contacts if c.foot == foot and c.starts_inside),
                        key=lambda c: c.start_s):
            if kin.size:
                d = c.start_s - kin
                k = int(np.argmin(np.abs(d)))
                if abs(d[k]) <= window_s:
                    offsets.append(float(d[k]))
        out[foot] = np.asarray(offsets, dtype=float)
    return out


def find_strides(
    contacts: Sequence[Contact],
    *,
    kinematic_heel_strikes: Mapping[str, np.ndarray] | None = None,
    match_s: float = 0.1,
) -> dict[str, list[Stride]]:
    """Strides of each foot (module docstring).

    Args:
        contacts: from :func:`assign_plates`.
        kinematic_heel_strikes: foot -> heel-strike times from the markers
            (:func:`heel_strikes_from_markers`); ``None``: plate heel strikes only.
        match_s: a plate contact starting within this time of a kinematic heel strike replaces
            it (the force gives the precise time).

    Returns:
        ``{"right": [...], "left": [...]}`` (feet present in the contacts or the kinematic heel
        strikes), strides in time order.
    """
    feet = {c.foot for c in contacts} | set(kinematic_heel_strikes or {})
    out: dict[str, list[Stride]] = {}
    for foot in sorted(feet, key=lambda f: (f != "right", f)):
        plate_hs = [c for c in contacts if c.foot == foot and c.starts_inside]
        events: list[tuple[float, str, Contact | None]] = []
        used: set[int] = set()
        for tk in (kinematic_heel_strikes or {}).get(foot, np.empty(0)):
            match = [
                k for k, c in enumerate(plate_hs)
                if abs(c.start_s - tk) <= match_s and k not in used
            ]
            if match:
                k = min(match, key=lambda k: abs(plate_hs[k].start_s - tk))
                used.add(k)
                events.append((plate_hs[k].start_s, "plate", plate_hs[k]))
            else:
                events.append((float(tk), "markers", None))
        for k, c in enumerate(plate_hs):
            if k not in used and all(abs(c.start_s - e[0]) > match_s for e in events):
                events.append((c.start_s, "plate", c))
        events.sort(key=lambda e: e[0])
        mine = [c for c in contacts if c.foot == foot]
        strides = []
        for (t0, src, contact), (t1, _, _) in zip(events[:-1], events[1:], strict=True):
            others = [] if contact is None else sorted({
                o.plate for o in mine  # the same foot on another plate during this stance
                if o.plate != contact.plate and o.start_s <= contact.end_s
                and o.end_s >= contact.start_s})
            if contact is None:
                reason = "its heel strike is not on a plate (found from the markers)"
            elif not contact.ends_inside:
                reason = f"its contact with plate {contact.plate!r} does not end inside the trial"
            elif not contact.end_s < t1:
                reason = (f"its contact with plate {contact.plate!r} lasts to the next heel "
                          "strike")
            elif others:
                reason = ("the foot on plates " + " and ".join(map(repr, [contact.plate, *others]))
                          + " at once")
            else:
                reason = ""
            strides.append(
                Stride(
                    foot=foot, start_s=t0, end_s=t1, start_source=src,
                    plate=contact.plate if contact is not None else None, clean=not reason,
                    reason=reason,
                )
            )
        out[foot] = strides
    return out

"""Functions of time that drive rheonomic constraints.

A driver's prescribed value (an angle in rad, or a point position in m) is a function of time with
its first and second derivatives. Everything is vectorised over frames:

- ``t: (n_frames,)`` seconds,
- scalar functions return ``(n_frames,)``; point trajectories return ``(n_frames, 2)``.

Provided: :class:`Constant`, :class:`Polynomial`, :class:`Sinusoid`, :class:`Analytic` (user
callables for value and derivatives), :class:`SampledTrajectory` (a sampled signal splined with
a quintic spline so that the second derivative is smooth), :class:`FrameValues` (one static
posture per frame: the value of the nearest frame, zero derivatives) and :class:`Scaled`
(``offset + k f(t)``, e.g. degrees or an anatomical angle to θ in rad). :func:`as_time_function`
turns plain numbers, ``(time, values)`` pairs and mappings from model files into one of these.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from fccf.engine.splines import interpolating_spline
from fccf.exceptions import ModelError

__all__ = [
    "TimeFunction",
    "Constant",
    "Polynomial",
    "Sinusoid",
    "Analytic",
    "SampledTrajectory",
    "FrameValues",
    "Scaled",
    "BatchColumn",
    "as_time_function",
]


class TimeFunction:
    """Base class: ``value(t)`` and its derivatives ``first(t)``, ``second(t)``, vectorised."""

    #: shape of one sample: ``()`` for a scalar function, ``(2,)`` for a point trajectory
    sample_shape: tuple[int, ...] = ()

    def value(self, t: np.ndarray) -> np.ndarray:
        """Value at times ``t: (n_frames,)``."""
        raise NotImplementedError

    def first(self, t: np.ndarray) -> np.ndarray:
        """First time derivative at ``t``."""
        raise NotImplementedError

    def second(self, t: np.ndarray) -> np.ndarray:
        """Second time derivative at ``t``."""
        raise NotImplementedError


def _times(t: np.ndarray | float) -> np.ndarray:
    return np.atleast_1d(np.asarray(t, dtype=float))


@dataclass(frozen=True)
class Constant(TimeFunction):
    """A constant value (scalar or vector); derivatives are zero."""

    c: float | tuple[float, ...]

    @property
    def sample_shape(self) -> tuple[int, ...]:  # type: ignore[override]
        """Shape of one sample."""
        return np.shape(self.c)

    def value(self, t: np.ndarray) -> np.ndarray:
        """Value at times ``t``."""
        t = _times(t)
        return np.broadcast_to(np.asarray(self.c, float), t.shape + np.shape(self.c)).copy()

    def first(self, t: np.ndarray) -> np.ndarray:
        """Zero."""
        return np.zeros(_times(t).shape + np.shape(self.c))

    def second(self, t: np.ndarray) -> np.ndarray:
        """Zero."""
        return np.zeros(_times(t).shape + np.shape(self.c))


@dataclass(frozen=True)
class Polynomial(TimeFunction):
    """``c0 + c1 t + c2 t² + ...`` (coefficients in increasing order)."""

    coefficients: tuple[float, ...]

    def value(self, t: np.ndarray) -> np.ndarray:
        """Value at times ``t``."""
        return np.polynomial.polynomial.polyval(_times(t), self.coefficients)

    def first(self, t: np.ndarray) -> np.ndarray:
        """First derivative."""
        c = np.polynomial.polynomial.polyder(self.coefficients, 1)
        return np.polynomial.polynomial.polyval(_times(t), c)

    def second(self, t: np.ndarray) -> np.ndarray:
        """Second derivative."""
        c = np.polynomial.polynomial.polyder(self.coefficients, 2)
        return np.polynomial.polynomial.polyval(_times(t), c)


@dataclass(frozen=True)
class Sinusoid(TimeFunction):
    """``offset + amplitude · sin(2π f t + phase)`` (f in Hz, phase in rad)."""

    amplitude: float
    frequency: float
    phase: float = 0.0
    offset: float = 0.0

    def value(self, t: np.ndarray) -> np.ndarray:
        """Value at times ``t``."""
        w = 2 * np.pi * self.frequency
        return self.offset + self.amplitude * np.sin(w * _times(t) + self.phase)

    def first(self, t: np.ndarray) -> np.ndarray:
        """First derivative."""
        w = 2 * np.pi * self.frequency
        return self.amplitude * w * np.cos(w * _times(t) + self.phase)

    def second(self, t: np.ndarray) -> np.ndarray:
        """Second derivative."""
        w = 2 * np.pi * self.frequency
        return -self.amplitude * w * w * np.sin(w * _times(t) + self.phase)


@dataclass(frozen=True)
class Analytic(TimeFunction):
    """User-supplied callables for the value and its first and second derivatives."""

    f: Callable[[np.ndarray], np.ndarray]
    df: Callable[[np.ndarray], np.ndarray]
    d2f: Callable[[np.ndarray], np.ndarray]

    def value(self, t: np.ndarray) -> np.ndarray:
        """Value at times ``t``."""
        return np.asarray(self.f(_times(t)), float)

    def first(self, t: np.ndarray) -> np.ndarray:
        """First derivative."""
        return np.asarray(self.df(_times(t)), float)

    def second(self, t: np.ndarray) -> np.ndarray:
        """Second derivative."""
        return np.asarray(self.d2f(_times(t)), float)


class BatchColumn(TimeFunction):
    """Column ``k`` of functions of time evaluated together: ``batch(t, order)`` returns the
    values (order 0) or first / second derivatives of all of them, ``(n_frames, m)`` (scalar
    functions) or ``(n_frames, m) + sample_shape``. The model's assembly evaluates the columns
    of one batch with one call."""

    def __init__(self, batch: Callable[[np.ndarray, int], np.ndarray], k: int,
                 sample_shape: tuple[int, ...] = ()) -> None:
        self.batch, self.k = batch, k
        self.sample_shape = tuple(sample_shape)

    def value(self, t: np.ndarray) -> np.ndarray:
        """Value at times ``t``."""
        return self.batch(_times(t), 0)[:, self.k].copy()

    def first(self, t: np.ndarray) -> np.ndarray:
        """First derivative."""
        return self.batch(_times(t), 1)[:, self.k].copy()

    def second(self, t: np.ndarray) -> np.ndarray:
        """Second derivative."""
        return self.batch(_times(t), 2)[:, self.k].copy()


class SampledTrajectory(TimeFunction):
    """A sampled signal ``values: (n_samples,)`` or ``(n_samples, 2)`` at ``time: (n_samples,)``,
    interpolated by a spline of degree ``degree`` (default 5: quintic, C⁴, so the second derivative
    used by accelerations is smooth). Outside the sampled span the spline extrapolates; a request
    further out than one sample interval raises :class:`~fccf.exceptions.ModelError`.
    """

    def __init__(self, time: np.ndarray, values: np.ndarray, *, degree: int = 5,
                 where: str = "sampled trajectory") -> None:
        time = np.asarray(time, dtype=float)
        values = np.asarray(values, dtype=float)
        #: what the trajectory drives, named in its errors (e.g. ``driver 'knee_r'``)
        self.where = where
        if time.ndim != 1 or len(time) < 2:
            raise ModelError(f"{where}: 'time' must be a 1-D array of >= 2 samples")
        if values.ndim == 0 or values.shape[0] != time.shape[0]:
            raise ModelError(
                f"{where}: {values.shape[0] if values.ndim else 1} values for {time.shape[0]} "
                "time samples"
            )
        if np.any(np.diff(time) <= 0):
            raise ModelError(f"{where}: 'time' must be strictly increasing")
        if not np.all(np.isfinite(values)):
            bad = np.unique(np.nonzero(~np.isfinite(values))[0])
            raise ModelError(f"{where}: non-finite values at samples {bad.tolist()} (t = "
                             f"{', '.join(f'{time[k]:g}' for k in bad[:5])} s)")
        k = int(min(degree, len(time) - 1))
        self._spline = interpolating_spline(time, values, k=k)
        self._d1 = self._spline.derivative(1)
        self._d2 = self._spline.derivative(2) if k >= 2 else None
        self.time = time
        self.sample_shape = values.shape[1:]
        self._span = (time[0] - (time[1] - time[0]), time[-1] + (time[-1] - time[-2]))

    def _check(self, t: np.ndarray) -> np.ndarray:
        t = _times(t)
        if np.any(t < self._span[0]) or np.any(t > self._span[1]):
            raise ModelError(
                f"{self.where}: samples on [{self.time[0]:g}, {self.time[-1]:g}] s (extended by "
                f"one step each side) were asked for t in [{t.min():g}, {t.max():g}] s"
            )
        return t

    def value(self, t: np.ndarray) -> np.ndarray:
        """Value at times ``t``."""
        return self._spline(self._check(t))

    def first(self, t: np.ndarray) -> np.ndarray:
        """First derivative."""
        return self._d1(self._check(t))

    def second(self, t: np.ndarray) -> np.ndarray:
        """Second derivative."""
        t = self._check(t)
        if self._d2 is None:
            return np.zeros(t.shape + self.sample_shape)
        return self._d2(t)


class FrameValues(TimeFunction):
    """Static postures: ``values[k]`` at ``times[k]`` (the nearest frame), zero derivatives.

    ``times: (n,)`` increasing (s), ``values: (n,)``. Used for a series of static postures
    (q̇ = q̈ = 0), where frame ``k``'s constraint must hold posture ``k``.
    """

    def __init__(self, times: np.ndarray, values: np.ndarray) -> None:
        self.times = np.asarray(times, float)
        self.values = np.asarray(values, float)

    def _index(self, t: np.ndarray) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, float))
        i = np.clip(np.searchsorted(self.times, t), 0, len(self.times) - 1)
        j = np.clip(i - 1, 0, len(self.times) - 1)
        return np.where(np.abs(self.times[j] - t) < np.abs(self.times[i] - t), j, i)

    def value(self, t: np.ndarray) -> np.ndarray:
        """The value of the frame nearest each time, ``(n_frames,)``."""
        return self.values[self._index(t)]

    def first(self, t: np.ndarray) -> np.ndarray:
        """Zero, ``(n_frames,)``."""
        return np.zeros(np.atleast_1d(np.asarray(t, float)).shape)

    def second(self, t: np.ndarray) -> np.ndarray:
        """Zero, ``(n_frames,)``."""
        return np.zeros(np.atleast_1d(np.asarray(t, float)).shape)


class Scaled(TimeFunction):
    """``offset + k f(t)`` of a scalar function ``f`` (derivatives ``k f'``, ``k f''``)."""

    def __init__(self, f: TimeFunction, k: float, offset: float = 0.0) -> None:
        self.f, self.k, self.offset = f, k, offset

    def value(self, t: np.ndarray) -> np.ndarray:
        """``offset + k f(t)``, ``(n_frames,)``."""
        return self.offset + self.k * np.asarray(self.f.value(t), float)

    def first(self, t: np.ndarray) -> np.ndarray:
        """``k f'(t)``, ``(n_frames,)``."""
        return self.k * np.asarray(self.f.first(t), float)

    def second(self, t: np.ndarray) -> np.ndarray:
        """``k f''(t)``, ``(n_frames,)``."""
        return self.k * np.asarray(self.f.second(t), float)


def as_time_function(spec: object, *, where: str = "driver",
                     shape: tuple[int, ...] | None = None) -> TimeFunction:
    """Turn ``spec`` into a :class:`TimeFunction`.

    Accepted: a TimeFunction; a number or a 2-sequence of numbers (constant); a ``(time, values)``
    tuple of arrays (sampled, splined); a mapping as in model files: ``{"constant": c}``,
    ``{"polynomial": [c0, c1, ...]}``, ``{"sine": {"amplitude", "frequency", "phase", "offset"}}``,
    ``{"time": [...], "values": [...]}``. ``where`` names the entry in error messages;
    ``shape``: the sample shape the caller needs (``()`` an angle, ``(2,)`` a point), checked on
    the functions made here (a :class:`TimeFunction` given as it is is the caller's: a subclass
    may not declare its ``sample_shape``).

    Raises:
        ModelError: ``spec`` is none of these (a value that is not a number, an empty
            polynomial, ...), or its samples have another shape than ``shape``.
    """
    try:
        fn = _as_time_function(spec, where)
    except ModelError:
        raise
    except (TypeError, ValueError, IndexError, KeyError) as exc:
        raise ModelError(f"{where}: cannot read a function of time from {spec!r} "
                         f"({type(exc).__name__}: {exc})") from None
    if (shape is not None and not isinstance(spec, TimeFunction)
            and tuple(fn.sample_shape) != tuple(shape)):
        need = "one value (an angle, rad)" if shape == () else f"values of shape {shape}"
        raise ModelError(f"{where}: needs a function of {need}; {spec!r} gives values of "
                         f"shape {tuple(fn.sample_shape)}")
    return fn


def _as_time_function(spec: object, where: str) -> TimeFunction:
    if isinstance(spec, TimeFunction):
        return spec
    if isinstance(spec, (int, float, np.integer, np.floating)) and not isinstance(
            spec, (bool, np.bool_)):
        return Constant(float(spec))
    if isinstance(spec, Mapping):
        keys = set(spec)
        if keys == {"constant"}:
            c = spec["constant"]
            return Constant(tuple(float(v) for v in c) if np.ndim(c) else float(c))
        if keys == {"polynomial"}:
            coef = tuple(float(v) for v in spec["polynomial"])
            if not coef:
                raise ModelError(f"{where}: 'polynomial' needs at least one coefficient")
            return Polynomial(coef)
        if keys == {"sine"}:
            s = dict(spec["sine"])
            allowed = {"amplitude", "frequency", "phase", "offset"}
            extra = set(s) - allowed
            if extra or not {"amplitude", "frequency"} <= set(s):
                raise ModelError(
                    f"{where}: 'sine' needs amplitude and frequency (optional phase, offset); "
                    f"got keys {sorted(s)}"
                )
            return Sinusoid(**{k: float(v) for k, v in s.items()})
        if keys in ({"time", "values"}, {"time", "values", "degree"}):
            return SampledTrajectory(
                np.asarray(spec["time"], float),
                np.asarray(spec["values"], float),
                degree=int(spec.get("degree", 5)), where=where,
            )
        raise ModelError(
            f"{where}: cannot read a function of time from keys {sorted(keys)}; use one of "
            "'constant', 'polynomial', 'sine', or 'time' + 'values'"
        )
    if isinstance(spec, tuple) and len(spec) == 2 and np.ndim(spec[0]) == 1 and len(spec[0]) > 2:
        return SampledTrajectory(np.asarray(spec[0], float), np.asarray(spec[1], float),
                                 where=where)
    arr = np.asarray(spec, dtype=float) if not callable(spec) else None
    if arr is not None and arr.shape == (2,):
        return Constant((float(arr[0]), float(arr[1])))
    raise ModelError(f"{where}: cannot interpret {spec!r} as a function of time")

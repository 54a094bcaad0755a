"""Signal processing for motion-capture data: filtering, gap filling, resampling, gait events.

Arrays are frames first: a signal is ``x: (n_frames,)`` or ``(n_frames, ...)`` (e.g. a marker
``(n_frames, 2)``); every function works along axis 0 and returns an array of the same shape.
Times are in s, rates and cut-offs in Hz, forces in N.

* :func:`lowpass` — zero-lag Butterworth (forward and backward pass, :func:`sosfiltfilt` of
  :func:`butterworth_sos`, the same filter as :func:`scipy.signal.sosfiltfilt` of
  :func:`scipy.signal.butter`, without importing :mod:`scipy.signal`) with the cut-off
  corrected for the dual pass
  (:func:`dual_pass_cutoff`), as Winter (2009, §3.4) does; 2nd order and 6 Hz are Winter's choices
  for gait markers. ``padlen="half"`` pads each end by half the record as OpenSim's
  ``InverseDynamicsTool`` does.
* :func:`filter_edge_frames`, :func:`filter_edge_mask` — how many frames at each end the filter's
  ends (the padding) still affect, from the dual-pass filter's own impulse response.
* :func:`residual_analysis` — Winter's residual method for choosing the cut-off.
* :func:`fill_gaps` — short NaN gaps interpolated (cubic spline by default), long gaps refused.
* :func:`resample` — a table (e.g. GRF at 600–1500 Hz) interpolated onto new times, with a message.
* :func:`detect_gait_events`, :func:`stride_percent` — heel strike / toe-off from the vertical GRF
  and time as % of stride.
* :func:`differentiate` — velocities and accelerations by central differences or a quintic spline.

Every error is a :class:`fccf.exceptions.DataError` naming the signal (``label``/marker) and frames.
Frame numbers in messages and results are **0-based** indices.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from fccf.engine.splines import interpolating_spline
from fccf.exceptions import DataError

__all__ = [
    "dual_pass_cutoff",
    "lowpass",
    "butterworth_sos",
    "sosfiltfilt",
    "filter_edge_frames",
    "filter_edge_mask",
    "ResidualAnalysis",
    "residual_analysis",
    "fill_gaps",
    "GAP_FILL_METHODS",
    "Resampled",
    "resample",
    "GaitEvents",
    "detect_gait_events",
    "stride_percent",
    "differentiate",
]

logger = logging.getLogger(__name__)


def _name(label: str | None) -> str:
    return f"signal {label!r}" if label else "signal"


def _frames_text(frames: np.ndarray, limit: int = 6) -> str:
    frames = np.asarray(frames)
    shown = ", ".join(str(int(f)) for f in frames[:limit])
    return shown + (f", ... ({len(frames)} frames)" if len(frames) > limit else "")


def _as_signal(x: object, *, label: str | None, min_frames: int = 1) -> np.ndarray:
    """``x`` as a float array, frames first, finite; else a DataError naming ``label``."""
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise DataError(f"{_name(label)}: not numeric data") from None
    if arr.ndim == 0:
        raise DataError(f"{_name(label)}: expected an array (n_frames, ...), got a scalar")
    if arr.shape[0] < min_frames:
        raise DataError(f"{_name(label)}: {arr.shape[0]} frames, at least {min_frames} are needed")
    return arr


def _check_finite(arr: np.ndarray, *, label: str | None, hint: str = "") -> None:
    bad = ~np.isfinite(arr.reshape(arr.shape[0], -1)).all(axis=1)
    if bad.any():
        raise DataError(
            f"{_name(label)}: NaN or infinite values at frames {_frames_text(np.flatnonzero(bad))}"
            + (f"; {hint}" if hint else "")
        )


def _check_rate(rate_hz: float) -> float:
    rate = float(rate_hz)
    if not math.isfinite(rate) or rate <= 0:
        raise DataError(f"sampling rate must be positive, got {rate_hz!r} Hz")
    return rate


# --------------------------------------------------------------------------------------------
# Butterworth low-pass
# --------------------------------------------------------------------------------------------


def dual_pass_cutoff(cutoff_hz: float, *, rate_hz: float, order: int = 2) -> float:
    """Design cut-off of each pass so that the forward-backward filter is -3 dB at ``cutoff_hz``.

    A digital Butterworth filter of order ``N`` and design cut-off ``f_d`` has
    ``|H(f)|² = 1 / (1 + (tan(πf/fs) / tan(πf_d/fs))^(2N))``. Filtering forward and backward
    squares the gain, so the dual-pass gain is ``1/√2`` where ``(tan(πf/fs)/tan(πf_d/fs))^(2N) =
    √2 - 1``. With ``C = (2^(1/2) - 1)^(1/(2N))`` (0.802 for N = 2, Winter 2009 §3.4.4.3) the design
    cut-off is ``f_d = fs/π · arctan(tan(π f_c/fs) / C)``, slightly above ``f_c``.

    Args:
        cutoff_hz: wanted -3 dB frequency of the forward-backward filter, Hz.
        rate_hz: sampling rate, Hz.
        order: order of each pass.

    Returns:
        The design cut-off of each pass, Hz.

    Raises:
        DataError: cut-off not between 0 and Nyquist, order not a positive integer.

    Examples:
        At 100 Hz, 6 Hz overall: ``f_d = 100/π · arctan(tan(0.06 π) / (√2 - 1)^(1/4))``.

        >>> import math
        >>> from fccf.motion.signal import dual_pass_cutoff
        >>> C = (math.sqrt(2) - 1) ** 0.25
        >>> round(C, 3)
        0.802
        >>> f_d = dual_pass_cutoff(6.0, rate_hz=100.0)
        >>> round(f_d, 4), round(100 / math.pi * math.atan(math.tan(0.06 * math.pi) / C), 4)
        (7.4309, 7.4309)
    """
    rate = _check_rate(rate_hz)
    fc = float(cutoff_hz)
    if not 0 < fc < rate / 2:
        raise DataError(
            f"cut-off {cutoff_hz!r} Hz must be between 0 and the Nyquist frequency {rate / 2:g} Hz"
        )
    if int(order) != order or order < 1:
        raise DataError(f"filter order must be a positive integer, got {order!r}")
    correction = (math.sqrt(2.0) - 1.0) ** (1.0 / (2 * order))
    return rate / math.pi * math.atan(math.tan(math.pi * fc / rate) / correction)


def lowpass(
    x: np.ndarray,
    *,
    rate_hz: float,
    cutoff_hz: float = 6.0,
    order: int = 2,
    correct_dual_pass: bool = True,
    label: str | None = None,
    padlen: int | str | None = None,
) -> np.ndarray:
    """Zero-lag low-pass Butterworth filter along axis 0.

    Each pass is a Butterworth filter of ``order``; it is run forward and backward
    (:func:`sosfiltfilt`, odd extension at the ends, as :func:`scipy.signal.sosfiltfilt`), which
    cancels the phase lag and doubles the order. With ``correct_dual_pass`` (default) the design
    cut-off is raised by :func:`dual_pass_cutoff` so that the overall gain is ``1/√2`` (-3 dB) at
    ``cutoff_hz``; without it the overall gain at ``cutoff_hz`` is 1/2.

    Args:
        x: ``(n_frames, ...)`` samples at ``rate_hz``; must be finite (fill gaps first).
        rate_hz: sampling rate, Hz. cutoff_hz: overall -3 dB frequency, Hz (Winter: 6 Hz for gait
        markers). order: order of each pass (2: Winter's and the paper's 2nd-order Butterworth).
        correct_dual_pass: apply the dual-pass cut-off correction.
        label: name of the signal for error messages.
        padlen: samples of point reflection (``2 x_0 - x_k``, which keeps the value and the slope
            at the end) added at each end before filtering and cut off after: ``None``
            (default) as :func:`scipy.signal.sosfiltfilt` (``3 (2 n_sections + 1)``, 9 for
            order 2); ``"half"``: half the record (at least the default), as OpenSim's
            ``InverseDynamicsTool`` pads its coordinates (``Storage::pad(getSize()/2)`` with
            ``Signal::Pad``'s reflect-and-negate, ``OpenSim/Tools/InverseDynamicsTool.cpp``,
            ``OpenSim/Common/Signal.cpp``); an integer: that many samples (< n_frames).
            Whatever the padding, the first and last :func:`filter_edge_frames` frames still
            depend on it.

    Returns:
        The filtered samples, the shape of ``x``.

    Raises:
        DataError: NaN in ``x``, cut-off not below Nyquist, too few frames for the filter.

    Examples:
        A constant passes unchanged (gain 1 at 0 Hz; the point reflection at the ends keeps
        it), and a sine at the cut-off comes out with amplitude 1/√2 = 0.7071 (1/2 without the
        dual-pass correction):

        >>> import numpy as np
        >>> from fccf.motion.signal import lowpass
        >>> x = np.full((50, 3), 2.5)                     # (n_frames, n_channels)
        >>> bool(np.allclose(lowpass(x, rate_hz=100.0, cutoff_hz=6.0), 2.5))
        True
        >>> t = np.arange(4000) / 1000.0                  # 4 s at 1000 Hz
        >>> y = np.sin(2 * np.pi * 6.0 * t)
        >>> middle = slice(1000, 3000)                    # away from the ends
        >>> round(float(np.abs(lowpass(y, rate_hz=1000.0)[middle]).max()), 4)
        0.7071
        >>> yf = lowpass(y, rate_hz=1000.0, correct_dual_pass=False)
        >>> round(float(np.abs(yf[middle]).max()), 4)
        0.5
    """
    rate = _check_rate(rate_hz)
    arr = _as_signal(x, label=label)
    _check_finite(arr, label=label, hint="fill gaps (fill_gaps) before filtering")
    design = dual_pass_cutoff(cutoff_hz, rate_hz=rate, order=order)  # also validates
    if not correct_dual_pass:
        design = float(cutoff_hz)
    sos = butterworth_sos(int(order), design, rate_hz=rate)
    default = 3 * (2 * len(sos) + 1 - min((sos[:, 2] == 0).sum(), (sos[:, 5] == 0).sum()))
    if arr.shape[0] <= default:
        raise DataError(
            f"{_name(label)}: {arr.shape[0]} frames; an order-{order} zero-lag filter needs more "
            f"than {default}"
        )
    if padlen is None:
        pad = int(default)
    elif padlen == "half":
        pad = max(int(default), arr.shape[0] // 2)
    elif isinstance(padlen, int | np.integer) and not isinstance(padlen, bool):
        pad = int(padlen)
        if not 0 <= pad < arr.shape[0]:
            raise DataError(f"{_name(label)}: padlen {pad} must be in 0..{arr.shape[0] - 1}")
    else:
        raise DataError(f"{_name(label)}: padlen must be None, 'half' or an integer, not "
                        f"{padlen!r}")
    return sosfiltfilt(sos, arr, padlen=pad)


def _dual_pass_kernel(sos: np.ndarray, *, derivative: int, floor: float = 1e-12) -> np.ndarray:
    """One-sided taps ``|k_d|, d = 0, 1, ...`` of the forward-backward filter's impulse response
    (the symmetric kernel ``h ⋆ h``) differenced ``derivative`` times (central second
    difference for 2, central first difference for 1), until the pole envelope falls below
    ``floor``."""
    radius = max(float(np.max(np.abs(np.roots([1.0, row[4], row[5]])))) if row[5] else
                 abs(float(row[4])) for row in sos)
    half = int(math.ceil(math.log(floor) / math.log(radius))) + 4 * len(sos) + 4
    impulse = np.zeros(2 * half + 1)
    impulse[half] = 1.0
    zero = np.zeros((len(sos), 2))
    y = _sosfilt(sos, impulse, zero)
    y = _sosfilt(sos, y[::-1], zero)[::-1]
    if derivative == 1:
        y = np.concatenate([[0.0], (y[2:] - y[:-2]) / 2.0, [0.0]])
    elif derivative == 2:
        y = np.concatenate([[0.0], y[2:] - 2.0 * y[1:-1] + y[:-2], [0.0]])
    return np.abs(y[half:])


def filter_edge_frames(
    *,
    rate_hz: float,
    cutoff_hz: float = 6.0,
    order: int = 2,
    correct_dual_pass: bool = True,
    derivative: int = 2,
    tolerance: float = 0.01,
) -> int:
    """Frames at each end of a record that the zero-lag filter's ends still affect.

    The output of :func:`lowpass` at frame ``i`` is the input convolved with the symmetric
    dual-pass kernel ``k`` (:func:`sosfiltfilt` of a unit impulse); the taps at distances
    ``> i`` from frame ``i`` reach beyond frame 0, into the padding, which is an extrapolation
    (point reflection keeps the value and slope at the end, not the curvature). With
    ``derivative`` (2 for accelerations, what inverse dynamics uses) the kernel is differenced
    as the derivative is, and frame ``i`` is an *edge* frame while the share of ``Σ|k|`` beyond
    distance ``i``, ``Σ_{d > i} |k_d| / Σ_d |k_d|``, exceeds ``tolerance``. The result is the
    number of such frames at each end (0-based frames ``0 .. e-1`` and ``n-e .. n-1``).

    Example: 2nd order, 6 Hz at 69.9 Hz (Winter's trial), no dual-pass correction: 12 frames
    for accelerations at 1 %; 10 for positions (``derivative=0``).

    Args:
        rate_hz: sampling rate, Hz.
        cutoff_hz: the filter's cut-off, Hz (as given to :func:`lowpass`).
        order: order of each pass.
        correct_dual_pass: the filter was designed with the dual-pass correction
            (:func:`dual_pass_cutoff`), as :func:`lowpass` by default.
        derivative: 0 (positions), 1 (velocities) or 2 (accelerations).
        tolerance: the largest share of the kernel allowed beyond frame 0 (above).

    Raises:
        DataError: bad rate, cut-off, order, derivative or tolerance.
    """
    rate = _check_rate(rate_hz)
    design = dual_pass_cutoff(cutoff_hz, rate_hz=rate, order=order)  # also validates
    if not correct_dual_pass:
        design = float(cutoff_hz)
    if derivative not in (0, 1, 2):
        raise DataError(f"filter_edge_frames: derivative must be 0, 1 or 2, not {derivative!r}")
    tol = float(tolerance)
    if not 0.0 < tol < 1.0:
        raise DataError(f"filter edge tolerance must be in (0, 1), got {tolerance!r}")
    taps = _dual_pass_kernel(butterworth_sos(int(order), design, rate_hz=rate),
                             derivative=int(derivative))
    total = taps[0] + 2.0 * taps[1:].sum()
    beyond = (taps[::-1].cumsum()[::-1] - taps) / total  # beyond[i] = Σ_{d > i} |k_d| / Σ|k|
    return int(np.argmax(beyond <= tol))


def filter_edge_mask(n_frames: int, edge_frames: int) -> np.ndarray:
    """``(n_frames,)`` bool, True for the first and last ``edge_frames`` frames."""
    n, e = int(n_frames), max(int(edge_frames), 0)
    mask = np.zeros(n, dtype=bool)
    mask[: min(e, n)] = True
    mask[max(n - e, 0):] = True
    return mask


def butterworth_sos(order: int, cutoff_hz: float, *, rate_hz: float) -> np.ndarray:
    """Digital Butterworth low-pass of ``order`` as second-order sections ``(n_sections, 6)``.

    Rows ``[b0, b1, b2, 1, a1, a2]`` (a first-order section for odd orders has ``b2 = a2 = 0``),
    each with unit gain at DC; the same filter as ``scipy.signal.butter(order, cutoff_hz,
    fs=rate_hz, output="sos")`` (whose sections may come in another order with the gain in the
    first): the analog prototype's poles ``s_k = ω_a exp(iπ(2k + N - 1)/(2N))``, ``k = 1..N``, at
    the pre-warped cut-off ``ω_a = 2 f_s tan(π f_c / f_s)``, mapped by the bilinear transform
    ``z = (2 f_s + s)/(2 f_s - s)``; the N zeros at ``z = -1``. Written out here so that filtering
    does not import :mod:`scipy.signal` (about 0.3 s, as it loads :mod:`scipy.stats`).
    """
    n = int(order)
    fs = float(rate_hz)
    warped = 2.0 * fs * math.tan(math.pi * float(cutoff_hz) / fs)
    k = np.arange(1, n + 1)
    s_poles = warped * np.exp(1j * np.pi * (2 * k + n - 1) / (2 * n))
    z_poles = (2.0 * fs + s_poles) / (2.0 * fs - s_poles)
    rows = []
    for zp in z_poles[z_poles.imag > 1e-12 * abs(z_poles)]:
        a1, a2 = -2.0 * zp.real, abs(zp) ** 2
        g = (1.0 + a1 + a2) / 4.0
        rows.append([g, 2.0 * g, g, 1.0, a1, a2])
    if n % 2:
        zr = float(z_poles[np.argmin(np.abs(z_poles.imag))].real)
        g = (1.0 - zr) / 2.0
        rows.append([g, g, 0.0, 1.0, -zr, 0.0])
    return np.asarray(rows, dtype=float)


def _sosfilt(sos: np.ndarray, x: np.ndarray, zi: np.ndarray) -> np.ndarray:
    """Cascade of second-order sections along axis 0 (direct form II transposed).

    ``zi: (n_sections, 2, *x.shape[1:])`` initial states. The recursion is sequential in time;
    each step works on every channel at once.
    """
    y = np.empty_like(x)
    z = zi.copy()
    coeffs = [tuple(float(c) for c in row) for row in sos]
    for i in range(x.shape[0]):
        v = x[i]
        for s, (b0, b1, b2, _, a1, a2) in enumerate(coeffs):
            out = b0 * v + z[s, 0]
            z[s, 0] = b1 * v - a1 * out + z[s, 1]
            z[s, 1] = b2 * v - a2 * out
            v = out
        y[i] = v
    return y


def _sosfilt_zi(sos: np.ndarray) -> np.ndarray:
    """Initial states ``(n_sections, 2)`` of the step response's steady state (unit input)."""
    zi = np.empty((len(sos), 2))
    scale = 1.0
    for s, (b0, b1, b2, _, a1, a2) in enumerate(sos):
        # (I - A^T) z = b[1:] - a[1:] b0, A the companion matrix of [1, a1, a2]
        m = np.array([[1.0 + a1, -1.0], [a2, 1.0]])
        zi[s] = scale * np.linalg.solve(m, np.array([b1 - a1 * b0, b2 - a2 * b0]))
        scale *= (b0 + b1 + b2) / (1.0 + a1 + a2)
    return zi


def sosfiltfilt(sos: np.ndarray, x: np.ndarray, *, padlen: int) -> np.ndarray:
    """Forward-backward (zero-phase) filtering along axis 0, as ``scipy.signal.sosfiltfilt``
    with ``padtype="odd"``: the signal is extended by ``padlen`` samples at each end by point
    reflection (``2 x_0 - x_k``), each pass starts from the steady state of a step of its first
    sample, and the extension is cut off again.

    Args:
        sos: ``(n_sections, 6)`` second-order sections (:func:`butterworth_sos`).
        x: ``(n_frames, ...)`` finite samples, ``n_frames > padlen``.
        padlen: samples added at each end.
    """
    x = np.asarray(x, dtype=float)
    if padlen:
        left = 2.0 * x[0] - x[padlen:0:-1]
        right = 2.0 * x[-1] - x[-2:-(padlen + 2):-1]
        ext = np.concatenate([left, x, right], axis=0)
    else:
        ext = x
    zi = _sosfilt_zi(sos).reshape((len(sos), 2) + (1,) * (x.ndim - 1))
    y = _sosfilt(sos, ext, zi * ext[0])
    y = _sosfilt(sos, y[::-1], zi * y[-1])[::-1]
    return y[padlen:ext.shape[0] - padlen] if padlen else y


@dataclass(frozen=True)
class ResidualAnalysis:
    """Result of :func:`residual_analysis` (Winter 2009, §3.4.4.3).

    Attributes:
        cutoffs_hz: ``(m,)`` cut-offs tried, Hz.
        residuals: ``(m,)`` RMS difference between the signal and its filtered version (signal
            units).
        noise_rms: intercept at 0 Hz of the straight line fitted to the high-cut-off residuals: the
            estimated RMS of the noise.
        slope: slope of that line, units per Hz.
        fit_from_hz: lowest cut-off used in the straight-line fit.
        suggested_cutoff_hz: cut-off where the residual curve falls to ``noise_rms`` (linear
            interpolation between the cut-offs tried): as much signal distortion as noise passed.
    """

    cutoffs_hz: np.ndarray
    residuals: np.ndarray
    noise_rms: float
    slope: float
    fit_from_hz: float
    suggested_cutoff_hz: float


def residual_analysis(
    x: np.ndarray,
    *,
    rate_hz: float,
    cutoffs: Sequence[float],
    order: int = 2,
    fit_from_hz: float | None = None,
    label: str | None = None,
) -> ResidualAnalysis:
    """Winter's residual analysis to choose a low-pass cut-off.

    For every cut-off ``f`` the residual ``R(f) = sqrt(mean((x - lowpass(x, f))²))`` is computed
    (over all frames and columns of ``x``). At high cut-offs the residual is mostly noise and falls
    on a straight line; its intercept at 0 Hz estimates the noise RMS. The suggested cut-off is
    where ``R(f)`` equals that intercept.

    Args:
        x: ``(n_frames, ...)`` raw samples.
        rate_hz: sampling rate, Hz.
        cutoffs: increasing cut-offs to try, Hz, below Nyquist (e.g. ``np.arange(1, 20.5, 0.5)``).
        order: filter order per pass. fit_from_hz: cut-offs ``>= fit_from_hz`` are fitted by the
        straight line (default: the upper
            half of the range, ``(min + max) / 2``).
        label: name of the signal for error messages.

    Raises:
        DataError: fewer than two cut-offs in the fit range, cut-offs not increasing, bad ``x``.
    """
    fc = np.asarray(cutoffs, dtype=float)
    if fc.ndim != 1 or fc.size < 3 or np.any(np.diff(fc) <= 0):
        raise DataError("residual_analysis: cutoffs must be at least 3 increasing values")
    arr = _as_signal(x, label=label)
    residuals = np.array(
        [
            math.sqrt(
                float(
                    np.mean(
                        (arr - lowpass(arr, rate_hz=rate_hz, cutoff_hz=f, order=order, label=label))
                        ** 2
                    )
                )
            )
            for f in fc
        ]
    )
    start = float((fc[0] + fc[-1]) / 2) if fit_from_hz is None else float(fit_from_hz)
    in_fit = fc >= start
    if in_fit.sum() < 2:
        raise DataError(
            f"residual_analysis: fewer than 2 cut-offs at or above fit_from_hz={start:g} Hz"
        )
    slope, intercept = np.polyfit(fc[in_fit], residuals[in_fit], 1)
    below = np.flatnonzero(residuals <= intercept)
    if below.size == 0:
        suggested = float(fc[-1])
    elif below[0] == 0:
        suggested = float(fc[0])
    else:
        k = int(below[0])
        r0, r1 = residuals[k - 1], residuals[k]
        suggested = float(fc[k - 1] + (r0 - intercept) / (r0 - r1) * (fc[k] - fc[k - 1]))
    return ResidualAnalysis(
        cutoffs_hz=fc,
        residuals=residuals,
        noise_rms=float(intercept),
        slope=float(slope),
        fit_from_hz=start,
        suggested_cutoff_hz=suggested,
    )


# --------------------------------------------------------------------------------------------
# Gaps
# --------------------------------------------------------------------------------------------


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive ``(first, last)`` frame indices of the runs of True in ``mask``."""
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2], strict=True)]


#: How :func:`fill_gaps` fills a gap (the ``"method"`` of its ``record`` entries), in words.
GAP_FILL_METHODS: dict[str, str] = {
    "cubic": "a not-a-knot cubic spline through the coordinate's valid frames",
    "linear": "linear interpolation between the neighbouring valid frames",
    "nearest": "the nearest valid sample held (a gap at the record's edge)",
}


def _fill_array(
    arr: np.ndarray, *, max_gap_frames: int, method: str, edges: str, label: str | None,
    record: list[dict[str, object]] | None = None,
) -> np.ndarray:
    flat = arr.reshape(arr.shape[0], -1).copy()
    n = flat.shape[0]
    missing = np.isnan(flat).any(axis=1)
    if not missing.any():
        return arr.copy()
    who = f"marker {label!r}" if label else "signal"
    if missing.all():
        raise DataError(f"{who}: no valid frame (all {n} frames are NaN)")
    runs = _runs(missing)
    too_long = [(a, b) for a, b in runs if b - a + 1 > max_gap_frames and a > 0 and b < n - 1]
    if too_long:
        listed = "; ".join(f"frames {a}–{b} ({b - a + 1} frames)" for a, b in too_long[:5])
        raise DataError(
            f"{who}: gap longer than max_gap_frames={max_gap_frames}: {listed} (0-based frame "
            f"indices); such gaps are not interpolated"
        )
    edge_runs = [(a, b) for a, b in runs if a == 0 or b == n - 1]
    if edge_runs and edges == "error":
        listed = "; ".join(f"frames {a}–{b}" for a, b in edge_runs)
        raise DataError(
            f"{who}: missing at the start or end of the record ({listed}, 0-based): cannot "
            f"interpolate; trim the trial or pass edges='nearest'"
        )
    if edge_runs:
        long_edge = [(a, b) for a, b in edge_runs if b - a + 1 > max_gap_frames]
        if long_edge:
            listed = "; ".join(f"frames {a}–{b}" for a, b in long_edge)
            raise DataError(
                f"{who}: gap longer than max_gap_frames={max_gap_frames} at the record's edge: "
                f"{listed} (0-based)"
            )
    frames = np.arange(n, dtype=float)
    for c in range(flat.shape[1]):
        col = flat[:, c]
        bad = np.isnan(col)
        if not bad.any():
            continue
        good = ~bad
        if good.sum() < 2:
            raise DataError(f"{who}: column {c} has fewer than 2 valid frames")
        used = "cubic" if method == "cubic" and good.sum() >= 4 else "linear"
        if used == "cubic":
            from scipy.interpolate import CubicSpline

            spline = CubicSpline(frames[good], col[good], extrapolate=False)
            filled = spline(frames[bad])
        else:
            filled = np.interp(frames[bad], frames[good], col[good])
        # Edge runs (edges="nearest"): hold the nearest valid sample.
        first, last = int(np.flatnonzero(good)[0]), int(np.flatnonzero(good)[-1])
        idx = np.flatnonzero(bad)
        filled = np.where(idx < first, col[first], filled)
        filled = np.where(idx > last, col[last], filled)
        col[bad] = filled
        if record is not None:
            by_method: dict[str, list[tuple[int, int]]] = {}
            for a, b in _runs(bad):
                by_method.setdefault("nearest" if a < first or b > last else used, []).append(
                    (a, b))
            for how, runs_c in by_method.items():
                record.append({"label": label, "column": c, "frames": runs_c, "method": how})
    return flat.reshape(arr.shape)


def fill_gaps(
    x: np.ndarray | Mapping[str, np.ndarray],
    *,
    max_gap_frames: int = 10,
    method: str = "cubic",
    edges: str = "error",
    label: str | None = None,
    record: list[dict[str, object]] | None = None,
) -> np.ndarray | dict[str, np.ndarray]:
    """Fill short NaN gaps of marker trajectories.

    A gap is a run of frames in which any coordinate is NaN. Gaps of at most ``max_gap_frames``
    frames are filled, each coordinate separately, by a not-a-knot cubic spline through all valid
    frames of that coordinate (``method="cubic"``; linear if fewer than 4 valid frames) or by linear
    interpolation (``method="linear"``). Longer gaps are not filled: they raise a DataError naming
    the marker and the frames. Gaps that touch the start or end of the record cannot be
    interpolated: ``edges="error"`` (default) raises, ``edges="nearest"`` holds the nearest valid
    sample (still at most ``max_gap_frames``).

    Args:
        x: ``(n_frames, ...)`` array, or a mapping marker name -> ``(n_frames, n_axes)`` array.
        max_gap_frames: longest gap filled, frames (default 10).
        method: ``"cubic"`` or ``"linear"``.
        edges: ``"error"`` or ``"nearest"``.
        label: marker name for messages when ``x`` is an array.
        record: a list that receives one entry per filled coordinate and method:
            ``{"label": marker name (or label), "column": coordinate index, "frames": [(first,
            last), ...] 0-based inclusive runs filled, "method": "cubic" | "linear" |
            "nearest"}`` (:data:`GAP_FILL_METHODS` says each in words); nothing for a signal
            without gaps. Callers report these: a fill is a decision about the data.

    Returns:
        A new array (or dict of new arrays) with the gaps filled.

    Raises:
        DataError: a gap longer than ``max_gap_frames`` (naming the marker and the 0-based frames),
            a gap at an edge with ``edges="error"``, all frames missing.
    """
    if method not in ("cubic", "linear"):
        raise DataError(f"fill_gaps: method must be 'cubic' or 'linear', not {method!r}")
    if edges not in ("error", "nearest"):
        raise DataError(f"fill_gaps: edges must be 'error' or 'nearest', not {edges!r}")
    if int(max_gap_frames) != max_gap_frames or max_gap_frames < 0:
        raise DataError("fill_gaps: max_gap_frames must be a non-negative integer")
    if isinstance(x, Mapping):
        return {
            name: _fill_array(
                _as_signal(values, label=name),
                max_gap_frames=int(max_gap_frames),
                method=method,
                edges=edges,
                label=name,
                record=record,
            )
            for name, values in x.items()
        }
    return _fill_array(
        _as_signal(x, label=label),
        max_gap_frames=int(max_gap_frames),
        method=method,
        edges=edges,
        label=label,
        record=record,
    )


# --------------------------------------------------------------------------------------------
# Resampling
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Resampled:
    """Result of :func:`resample`.

    Attributes:
        data: the resampled data, of the input's kind (DataFrame, ForcePlateData or array).
        time: ``(m,)`` the new times, s. original_rate_hz: mean rate of the input, Hz.
        new_rate_hz: mean rate of ``time``, Hz (NaN for a single sample).
        message: what was done, e.g. ``"resampled 1501 samples at 600 Hz to 151 samples at 60 Hz
            by linear interpolation"``; also logged at INFO level on ``fccf.motion.signal``.
    """

    data: object
    time: np.ndarray
    original_rate_hz: float
    new_rate_hz: float
    message: str


def _mean_rate(t: np.ndarray) -> float:
    if len(t) < 2 or t[-1] <= t[0]:
        return math.nan
    return float((len(t) - 1) / (t[-1] - t[0]))


def _interp_columns(
    t_old: np.ndarray, values: np.ndarray, t_new: np.ndarray, method: str
) -> np.ndarray:
    flat = values.reshape(values.shape[0], -1)
    if method == "cubic" and len(t_old) >= 4:
        from scipy.interpolate import CubicSpline

        out = CubicSpline(t_old, flat, axis=0)(t_new)
    else:
        out = np.column_stack([np.interp(t_new, t_old, flat[:, c]) for c in range(flat.shape[1])])
    return out.reshape((len(t_new),) + values.shape[1:])


def resample(
    table: pd.DataFrame | np.ndarray | object,
    *,
    new_time: np.ndarray,
    time: np.ndarray | None = None,
    method: str = "linear",
    antialias_cutoff_hz: float | None = None,
    label: str | None = None,
) -> Resampled:
    """Interpolate data recorded at one rate (e.g. GRF at 1500 Hz) onto other times (e.g. markers).

    Args:
        table: a DataFrame with a ``time`` column (all other columns are resampled), a
            :class:`fccf.motion.io.ForcePlateData`, or an array ``(n, ...)`` with ``time=``.
        new_time: ``(m,)`` increasing times, s, inside the input's time range (up to half an input
            sample beyond either end is accepted and takes the end value).
        time: ``(n,)`` times of an array input.
        method: ``"linear"`` (default; no overshoot at force-plate contact edges) or ``"cubic"``.
        antialias_cutoff_hz: if given, :func:`lowpass` the input at this cut-off before
            interpolating (advisable when down-sampling noisy data; it smears contact edges).
        label: name for messages.

    Returns:
        :class:`Resampled` with the data of the input's kind and a message saying what was done.

    Raises:
        DataError: no time, time not increasing, ``new_time`` outside the recorded range.
    """
    from fccf.motion.io import (
        ForcePlateData,  # local import: motion_io does not import signal
    )

    if method not in ("linear", "cubic"):
        raise DataError(f"resample: method must be 'linear' or 'cubic', not {method!r}")
    who = label or "data"
    if isinstance(table, pd.DataFrame):
        if "time" not in table.columns:
            raise DataError(f"resample {who}: the table has no 'time' column")
        t_old = table["time"].to_numpy(dtype=float)
        columns = [c for c in table.columns if c != "time"]
        try:
            values = table[columns].to_numpy(dtype=float)
        except (TypeError, ValueError):
            raise DataError(f"resample {who}: non-numeric columns") from None
    elif isinstance(table, ForcePlateData):
        t_old = np.asarray(table.time, dtype=float)
        values = np.concatenate([table.force, table.cop, table.torque], axis=1)
        who = label or table.source or "force plate"
    else:
        if time is None:
            raise DataError(f"resample {who}: an array needs time=")
        t_old = np.asarray(time, dtype=float)
        values = _as_signal(table, label=label)
        if values.shape[0] != t_old.shape[0]:
            raise DataError(f"resample {who}: {values.shape[0]} samples but {t_old.shape[0]} times")
    t_new = np.asarray(new_time, dtype=float).reshape(-1)
    if t_old.size < 2 or np.any(np.diff(t_old) <= 0) or not np.isfinite(t_old).all():
        raise DataError(f"resample {who}: time must have at least 2 increasing finite values")
    if t_new.size == 0 or np.any(np.diff(t_new) <= 0) or not np.isfinite(t_new).all():
        raise DataError(f"resample {who}: new_time must be increasing finite values")
    tol = 0.5 * float(np.median(np.diff(t_old)))
    if t_new[0] < t_old[0] - tol or t_new[-1] > t_old[-1] + tol:
        raise DataError(
            f"resample {who}: new times {t_new[0]:g}–{t_new[-1]:g} s are outside the recorded "
            f"range {t_old[0]:g}–{t_old[-1]:g} s"
        )
    t_eval = np.clip(t_new, t_old[0], t_old[-1])
    rate_old, rate_new = _mean_rate(t_old), _mean_rate(t_new)
    if antialias_cutoff_hz is not None:
        values = lowpass(values, rate_hz=rate_old, cutoff_hz=antialias_cutoff_hz, label=label)
    out = _interp_columns(t_old, values, t_eval, method)
    message = (
        f"{who}: resampled {len(t_old)} samples at {rate_old:.6g} Hz to {len(t_new)} samples at "
        f"{rate_new:.6g} Hz by {method} interpolation"
        + (
            f" after a {antialias_cutoff_hz:g} Hz low-pass"
            if antialias_cutoff_hz is not None
            else ""
        )
    )
    logger.info(message)
    if isinstance(table, pd.DataFrame):
        data: object = pd.DataFrame(out, columns=columns)
        data.insert(0, "time", t_new)
        data.attrs.update(table.attrs)
    elif isinstance(table, ForcePlateData):
        data = replace(table, time=t_new, force=out[:, 0:3], cop=out[:, 3:6], torque=out[:, 6:9])
    else:
        data = out
    return Resampled(
        data=data, time=t_new, original_rate_hz=rate_old, new_rate_hz=rate_new, message=message
    )


# --------------------------------------------------------------------------------------------
# Gait events
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class GaitEvents:
    """Heel strikes and toe-offs of one foot.

    Attributes:
        heel_strike_frames: ``(k,)`` 0-based frame indices of heel strike (first frame of contact).
        toe_off_frames: ``(j,)`` 0-based frame indices of toe-off (first frame without contact).
        heel_strike_times: ``(k,)`` s. toe_off_times: ``(j,)`` s.
        threshold_n: vertical-force threshold used for detection (``None`` for tabulated events).
    """

    heel_strike_frames: np.ndarray
    toe_off_frames: np.ndarray
    heel_strike_times: np.ndarray
    toe_off_times: np.ndarray
    threshold_n: float | None = None


def _crossing_time(t: np.ndarray, f: np.ndarray, k: int, threshold: float) -> float:
    """Time at which ``f`` crosses ``threshold`` between frames ``k-1`` and ``k`` (linear)."""
    f0, f1 = f[k - 1], f[k]
    if f1 == f0:
        return float(t[k])
    s = (threshold - f0) / (f1 - f0)
    return float(t[k - 1] + min(max(s, 0.0), 1.0) * (t[k] - t[k - 1]))


def detect_gait_events(
    fy: np.ndarray,
    *,
    time: np.ndarray,
    threshold_n: float = 20.0,
    min_duration_s: float = 0.05,
) -> GaitEvents:
    """Heel strike and toe-off of one foot from its vertical ground reaction force.

    The foot is in contact where ``fy >= threshold_n``. Contact phases shorter than
    ``min_duration_s`` between two swing phases (noise spikes) are dropped, then swing phases
    shorter than ``min_duration_s`` between two contacts are merged into the contact; phases that
    touch the start or end of the record are kept. A heel strike is the first frame of
    a contact phase that starts after the first frame; a toe-off the first frame after a contact
    phase that ends before the last frame (a record that starts or ends in contact has no event
    there). Event times are the threshold crossings interpolated linearly between the frames.

    Args:
        fy: ``(n_frames,)`` vertical GRF, N (upwards positive).
        time: ``(n_frames,)`` s, increasing.
        threshold_n: contact threshold, N (default 20 N).
        min_duration_s: shortest contact or interior swing phase kept, s.

    Raises:
        DataError: NaN in ``fy``, shapes differ, time not increasing.
    """
    f = _as_signal(fy, label="fy", min_frames=2).reshape(-1)
    t = np.asarray(time, dtype=float).reshape(-1)
    if t.shape != f.shape:
        raise DataError(f"detect_gait_events: fy has {f.size} frames but time has {t.size}")
    _check_finite(f, label="fy")
    if np.any(np.diff(t) <= 0):
        raise DataError("detect_gait_events: time must increase")
    contact = f >= threshold_n
    n = f.size
    for state in (True, False):
        for a, b in _runs(contact == state):
            interior = a > 0 and b < n - 1
            if interior and t[b] - t[a] < min_duration_s:
                contact[a : b + 1] = not state
    change = np.flatnonzero(np.diff(contact.astype(np.int8))) + 1
    hs = np.array([k for k in change if contact[k]], dtype=int)
    to = np.array([k for k in change if not contact[k]], dtype=int)
    return GaitEvents(
        heel_strike_frames=hs,
        toe_off_frames=to,
        heel_strike_times=np.array([_crossing_time(t, f, k, threshold_n) for k in hs]),
        toe_off_times=np.array([_crossing_time(t, f, k, threshold_n) for k in to]),
        threshold_n=float(threshold_n),
    )


def stride_percent(
    time: np.ndarray,
    *,
    heel_strike_times: Sequence[float] | np.ndarray,
    extrapolate: bool = False,
) -> np.ndarray:
    """Time as percent of stride: ``(n,)`` with 0 at a heel strike and 100 at the next one.

    Between heel strikes ``k`` and ``k + 1`` (0-based) the value is
    ``100 k + 100 (t - hs_k) / (hs_{k+1} - hs_k)``, so the first stride runs 0–100, the second
    100–200, ... (take ``% 100`` for the phase within each stride). Times before the first or after
    the last heel strike are NaN, or with ``extrapolate=True`` extended with the first/last stride's
    duration (negative before the first heel strike).

    Args:
        time: times ``(n,)``, s.
        heel_strike_times: heel strikes of one foot, s, increasing (at least two).
        extrapolate: extend before the first and after the last heel strike instead of NaN.

    Raises:
        DataError: fewer than two heel strikes, heel strikes not increasing.
    """
    t = np.asarray(time, dtype=float).reshape(-1)
    hs = np.asarray(heel_strike_times, dtype=float).reshape(-1)
    if hs.size < 2:
        raise DataError(f"stride_percent: need at least 2 heel strikes, got {hs.size}")
    if np.any(np.diff(hs) <= 0) or not np.isfinite(hs).all():
        raise DataError("stride_percent: heel strike times must be increasing")
    percent = np.interp(t, hs, 100.0 * np.arange(hs.size))
    before, after = t < hs[0], t > hs[-1]
    if extrapolate:
        percent[before] = 100.0 * (t[before] - hs[0]) / (hs[1] - hs[0])
        percent[after] = 100.0 * (hs.size - 1) + 100.0 * (t[after] - hs[-1]) / (hs[-1] - hs[-2])
    else:
        percent[before | after] = np.nan
    return percent


# --------------------------------------------------------------------------------------------
# Derivatives
# --------------------------------------------------------------------------------------------


def differentiate(
    x: np.ndarray,
    *,
    rate_hz: float,
    order: int = 1,
    method: str = "central",
    label: str | None = None,
) -> np.ndarray:
    """First or second time derivative along axis 0 of samples at a constant rate.

    ``method="central"``: central differences in the interior, ``(x[i+1] - x[i-1]) / (2Δt)`` and
    ``(x[i+1] - 2x[i] + x[i-1]) / Δt²`` (Winter's finite differences), with second-order one-sided
    differences at the first and last frames. ``method="spline"``: derivative of the quintic
    interpolating spline (:func:`fccf.engine.splines.interpolating_spline`, ``k=5``: the
    not-a-knot spline :func:`scipy.interpolate.make_interp_spline` also makes).

    Args:
        x: ``(n_frames, ...)`` finite samples (filter first: differences amplify noise).
        rate_hz: sampling rate, Hz. order: 1 (velocity) or 2 (acceleration).
        method: ``"central"`` or ``"spline"``.
        label: name for messages.

    Returns:
        The derivative, the shape of ``x`` (units of ``x`` per s, or per s²).

    Raises:
        DataError: NaN in ``x``, too few frames, unknown order or method.

    Examples:
        Central (and second-order one-sided) differences are exact on a parabola:
        ``d(t²)/dt = 2t``, ``d²(t²)/dt² = 2``.

        >>> import numpy as np
        >>> from fccf.motion.signal import differentiate
        >>> t = np.arange(6) * 0.1                        # 10 Hz
        >>> differentiate(t**2, rate_hz=10.0)
        array([0. , 0.2, 0.4, 0.6, 0.8, 1. ])
        >>> differentiate(t**2, rate_hz=10.0, order=2)
        array([2., 2., 2., 2., 2., 2.])
    """
    rate = _check_rate(rate_hz)
    if order not in (1, 2):
        raise DataError(f"differentiate: order must be 1 or 2, not {order!r}")
    if method not in ("central", "spline"):
        raise DataError(f"differentiate: method must be 'central' or 'spline', not {method!r}")
    need = {"central": 2 + order, "spline": 6}[method]
    arr = _as_signal(x, label=label, min_frames=need)
    _check_finite(arr, label=label, hint="fill gaps before differentiating")
    dt = 1.0 / rate
    if method == "spline":
        t = np.arange(arr.shape[0]) * dt
        return interpolating_spline(t, arr, k=5).derivative(order)(t)
    if order == 1:
        return np.gradient(arr, dt, axis=0, edge_order=2)
    out = np.empty_like(arr)
    out[1:-1] = (arr[2:] - 2.0 * arr[1:-1] + arr[:-2]) / dt**2
    out[0] = (2.0 * arr[0] - 5.0 * arr[1] + 4.0 * arr[2] - arr[3]) / dt**2
    out[-1] = (2.0 * arr[-1] - 5.0 * arr[-2] + 4.0 * arr[-3] - arr[-4]) / dt**2
    return out

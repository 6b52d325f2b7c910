"""Rate-loop step response by windowed Wiener deconvolution, the method of PX4 Flight Review.

Flight Review (``plot_app/pid_analysis.py``, after Plasmatree's PID-Analyzer) estimates the step
response of each rate axis from the rate setpoint ``u`` and the measured rate ``y`` of a whole
flight; this follows it:

1. resample both on a uniform grid;
2. cut ``frame_s`` (1 s) frames, ``superpos`` (16) per frame length, each Hann-windowed;
3. per frame, the impulse response ``h = Re IFFT(G conj(H) / (|H|^2 + 1 / sn))`` with
   ``H, G = FFT(u), FFT(y)`` (zero-padded to a multiple of 1024) and a signal-to-noise weight
   ``sn`` of 10 below ``cut_hz`` (25 Hz) falling smoothly (a Gaussian of 1/6 of the pass band)
   to ~0 above it, so content above the cut is not trusted;
4. the step response is the cumulative sum of ``h`` over the first ``response_s`` (0.5 s);
5. frames whose largest ``|u|`` is below ``min_input_deg_s`` (20 deg/s) are dropped: too little
   input to deconvolve.

6. the response is Flight Review's weighted mode average (``weighted_mode_avr``): at each time,
   a histogram of the frames' values over [-1.5, 3.5] in 1000 bins, smoothed by a Gaussian of
   7 bins along the values and normalised to its peak ``p``; the response is the mean value
   weighted by ``p^2``. It follows the frames that agree and ignores the few that do not, where
   the plain mean (also given) is pulled by frames that carry little real input.

The band is the frames' interquartile range at each time. From the response: rise time (10 %
to 90 % of the final value), overshoot (peak over final, in %), settling time (the last time
the response is outside +-5 % of the final value); the final value is the mean over the last
40 % of the window. numpy and scipy (FFT, Gaussian filter), no IO.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from quadtune.core.errors import LogError

F64 = NDArray[np.float64]

__all__ = [
    "StepResponse",
    "step_metrics",
    "step_response",
    "weighted_mode_average",
    "wiener_deconvolution",
]

FRAME_S = 1.0
RESPONSE_S = 0.5
CUT_HZ = 25.0
SUPERPOS = 16
MIN_INPUT_DEG_S = 20.0
SETTLE_BAND = 0.05
HIST_RANGE = (-1.5, 3.5)
HIST_BINS = 1000
HIST_SMOOTH_BINS = 7


@dataclass(frozen=True)
class StepResponse:
    """The mean step response of one rate axis and its figures."""

    t_s: F64
    response: F64  # Flight Review's weighted mode average
    mean: F64  # the plain mean over the frames
    band_low: F64  # 25th percentile of the frames
    band_high: F64  # 75th percentile
    histogram: F64  # (HIST_BINS // 4, samples) smoothed histogram, rows from HIST_RANGE[0] up
    n_frames: int  # frames kept (enough input)
    n_frames_total: int
    final_value: float
    rise_time_s: float | None
    overshoot_pct: float | None
    settling_time_s: float | None
    peak_time_s: float | None


def _snr_weight(n_fft: int, dt_s: float, cut_hz: float) -> F64:
    """Flight Review's ``sn``: 10 in the pass band, smoothly to ~1e-8 above ``cut_hz``."""
    from scipy.ndimage import gaussian_filter1d

    freq = np.abs(np.fft.fftfreq(n_fft, dt_s))
    above = (freq >= cut_hz).astype(float)
    n_pass = float(np.sum(1.0 - above))
    smooth = gaussian_filter1d(above, max(n_pass / 6.0, 1e-9))
    span = smooth.max() - smooth.min()
    if span > 1e-10:
        smooth = (smooth - smooth.min()) / span
    return 10.0 * (1.0 - smooth + 1e-9)


def wiener_deconvolution(u: F64, y: F64, dt_s: float, cut_hz: float = CUT_HZ) -> F64:
    """Impulse responses (frames, samples) of ``y`` to ``u``, frames along axis 0.

    Real signals: the half spectrum (``rfft``) gives the same result as Flight Review's full
    one, at half the work; ``sn`` is taken from the full-spectrum definition.
    """
    n = u.shape[-1]
    n_fft = n + (1024 - n % 1024)
    h = np.fft.rfft(u, n_fft, axis=-1)
    g = np.fft.rfft(y, n_fft, axis=-1)
    sn = _snr_weight(n_fft, dt_s, cut_hz)[: n_fft // 2 + 1]
    hc = np.conj(h)
    return np.fft.irfft(g * hc / (h * hc + 1.0 / sn), n_fft, axis=-1)


def _frames(x: F64, flen: int, shift: int) -> F64:
    count = (x.size - flen) // shift
    idx = np.arange(flen)[None, :] + shift * np.arange(count)[:, None]
    return x[idx]


def weighted_mode_average(responses: F64) -> tuple[F64, F64]:
    """Flight Review's response from (frames, samples): the ``p^2``-weighted histogram mean.

    Returns the response and the smoothed, peak-normalised histogram (bins, samples).
    """
    from scipy.ndimage import gaussian_filter1d

    lo, hi = HIST_RANGE
    n_t = responses.shape[1]
    idx = np.floor((responses - lo) / (hi - lo) * HIST_BINS).astype(np.int64)
    inside = (idx >= 0) & (idx < HIST_BINS)
    cols = np.broadcast_to(np.arange(n_t), responses.shape)
    hist = np.zeros((HIST_BINS, n_t))
    np.add.at(hist, (idx[inside], cols[inside]), 1.0)
    smooth = gaussian_filter1d(hist, HIST_SMOOTH_BINS, axis=0, mode="constant")
    peak = smooth.max(axis=0)
    smooth = smooth / np.where(peak > 0, peak, 1.0)
    centres = lo + (np.arange(HIST_BINS) + 0.5) * (hi - lo) / HIST_BINS
    w = smooth * smooth
    total = w.sum(axis=0)
    avr = np.where(
        total > 0, (centres[:, None] * w).sum(axis=0) / np.where(total > 0, total, 1), 0.0
    )
    return avr, smooth


def _crossing(t: F64, r: F64, level: float) -> float | None:
    """First time ``r`` reaches ``level`` (linearly interpolated), or None."""
    above = np.flatnonzero(r >= level)
    if not above.size:
        return None
    i = int(above[0])
    if i == 0:
        return float(t[0])
    f = (level - r[i - 1]) / (r[i] - r[i - 1])
    return float(t[i - 1] + f * (t[i] - t[i - 1]))


def step_metrics(
    t_s: F64, response: F64
) -> tuple[float, float | None, float | None, float | None, float | None]:
    """final value, rise time 10-90 %, overshoot %, settling time (5 %), peak time."""
    tail = response[int(0.6 * response.size) :]
    final = float(tail.mean())
    if not final > 0.05:
        return final, None, None, None, None
    t10, t90 = _crossing(t_s, response, 0.1 * final), _crossing(t_s, response, 0.9 * final)
    rise = None if t10 is None or t90 is None else t90 - t10
    k = int(np.argmax(response))
    overshoot = max(float(response[k]) / final - 1.0, 0.0) * 100.0
    outside = np.flatnonzero(np.abs(response - final) > SETTLE_BAND * final)
    if not outside.size:
        settle: float | None = float(t_s[0])
    elif outside[-1] + 1 < t_s.size:
        settle = float(t_s[outside[-1] + 1])
    else:  # still outside the band at the end of the window
        settle = None
    return final, rise, overshoot, settle, float(t_s[k])


def step_response(
    u_deg_s: F64,
    y_deg_s: F64,
    dt_s: float,
    *,
    frame_s: float = FRAME_S,
    response_s: float = RESPONSE_S,
    min_input_deg_s: float = MIN_INPUT_DEG_S,
) -> StepResponse:
    """The mean step response of ``y`` to ``u`` (uniformly sampled at ``dt_s``, deg/s).

    Raises :class:`LogError` when the signals are shorter than one frame or no frame has
    ``min_input_deg_s`` of input.
    """
    u, y = np.asarray(u_deg_s, float), np.asarray(y_deg_s, float)
    flen, rlen = int(frame_s / dt_s), int(response_s / dt_s)
    shift = max(flen // SUPERPOS, 1)
    if u.size < flen + shift:
        raise LogError(
            f"expected at least {frame_s + shift * dt_s:g} s of rates, got {u.size * dt_s:.2f} s"
        )
    win = np.hanning(flen)
    fu, fy = _frames(u, flen, shift) * win, _frames(y, flen, shift) * win
    keep = np.max(np.abs(fu), axis=1) >= min_input_deg_s
    if not keep.any():
        raise LogError(
            f"no {frame_s:g} s frame with a rate setpoint of {min_input_deg_s:g} deg/s or more"
            f" (largest {float(np.max(np.abs(u))):.1f} deg/s): no fast manoeuvres"
        )
    resp = np.cumsum(wiener_deconvolution(fu[keep], fy[keep], dt_s)[:, :rlen], axis=1)
    avr, hist = weighted_mode_average(resp)
    t = np.arange(rlen, dtype=float) * dt_s
    final, rise, over, settle, peak = step_metrics(t, avr)
    return StepResponse(
        t_s=t,
        response=avr,
        mean=resp.mean(axis=0),
        band_low=np.percentile(resp, 25, axis=0),
        band_high=np.percentile(resp, 75, axis=0),
        histogram=hist.reshape(HIST_BINS // 4, 4, -1).sum(axis=1),
        n_frames=int(keep.sum()),
        n_frames_total=int(keep.size),
        final_value=final,
        rise_time_s=rise,
        overshoot_pct=over,
        settling_time_s=settle,
        peak_time_s=peak,
    )

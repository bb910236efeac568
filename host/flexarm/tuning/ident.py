"""flexarm.tuning.ident: modal identification of a flexible arm from one short excitation.

Pure numpy/scipy; no CAN. The console and `flexarm identify` feed it traces captured
through the firmware's trace buffer; tests feed it sim_plant directly.

The experiment (see `excitation`): one joint gets a rest-to-rest velocity pulse
(smoothstep position blend of amplitude A over T seconds, peak velocity 1.5 A/T,
so the command is amplitude limited) while every joint's position gain is zero, so
after the pulse both velocity-loop amplifiers are commanded zero velocity: the arm
rings down in exactly the `joints=servo` configuration of `flexarm-plant modes`.

Estimation (`identify`):
  1. ring-down segment: from `settle_s` after the end of the pulse to the end of the
     record, every tip-acceleration channel, mean removed;
  2. anti-alias decimation to `fs_fit` (default 50 Hz, zero-phase FIR) so that the
     1-3 Hz poles are not crowded at z = 1;
  3. multi-channel matrix pencil (Hua and Sarkar's total-least-squares pencil on the
     channels' Hankel matrices stacked row-wise, so all channels share the poles):
     z = eig(V1^+ V2) of the leading right singular vectors, s = fs ln z,
     f_n = |s| / 2 pi, zeta = -Re(s) / |s| (undamped natural frequency, as
     `flexarm-plant modes` and the shaper take it);
  4. modes kept: complex poles in [fmin, fmax] Hz with 0 < zeta < 0.7 whose fitted
     amplitude (least-squares complex residues on the ring-down) is at least
     `min_rel_amplitude` of the strongest one; nearby poles from different fits are
     merged;
     the modal model must explain at least min_r2 of the ring-down's variance, and
     a group of estimates is a mode only if it appears in at least 60 % of the fits
     and its frequency spread is below max_rel_spread (noise poles wander);
  5. uncertainty: the fit is repeated for every decimation phase and several model
     orders; frequency_hz_std / damping_ratio_std are the sample standard deviations
     of the estimates over those fits (a spread, not a guaranteed bound);
  6. cross-check: the spectrum of the record (Hann, zero padded) and the H1 frequency
     response from the known excitation to each channel (Welch cross/auto spectra),
     with the ordinary coherence, are reported at each identified frequency; the
     log decrement of the dominant mode's band-passed ring-down is reported as an
     independent damping estimate.
"""
import math

import numpy as np
from scipy import signal

from flexarm_protocol.generated import TICK_HZ

EXCITATION_MAX_S = 5.0


def smoothstep_velocity(t, amplitude, duration):
    """Velocity of the rest-to-rest smoothstep blend 3 s^2 - 2 s^3 (s = t / duration),
    the profile the firmware's move produces: 6 A s (1 - s) / T, peak 1.5 A / T."""
    t = np.asarray(t, dtype=float)
    s = np.clip(t / duration, 0.0, 1.0)
    v = 6.0 * amplitude * s * (1.0 - s) / duration
    return np.where((t >= 0) & (t < duration), v, 0.0)


def excitation(amplitude_rad, duration_s, fs=float(TICK_HZ), pre_s=0.1, total_s=2.048):
    """The known excitation as sampled velocity (rad/s) at fs: zero for pre_s, the
    pulse, zero to total_s. Returns (t, v)."""
    if not 0 < duration_s <= EXCITATION_MAX_S:
        raise ValueError(f"excitation: pulse duration must be in (0, {EXCITATION_MAX_S}] s")
    n = int(round(total_s * fs))
    t = np.arange(n) / fs
    return t, smoothstep_velocity(t - pre_s, amplitude_rad, duration_s)


def _matrix_pencil(y, order, rows=None):
    """Poles z (discrete) of a multi-channel free response y[n, ch] via TLS pencil."""
    n, nch = y.shape
    L = rows or max(order + 1, n // 3)
    L = min(L, n - order - 1)
    blocks = []
    for c in range(nch):
        col = y[:, c]
        # Hankel: rows i = 0..n-L-1, columns j = 0..L  -> H[i, j] = y[i + j]
        idx = np.arange(n - L)[:, None] + np.arange(L + 1)[None, :]
        blocks.append(col[idx])
    H = np.vstack(blocks)
    _, _, vh = np.linalg.svd(H, full_matrices=False)
    v = vh[:order].conj().T           # (L+1) x order
    v1, v2 = v[:-1], v[1:]
    return np.linalg.eigvals(np.linalg.pinv(v1) @ v2)


def _residues(y, z):
    """Least-squares complex amplitudes of y[n, ch] = sum_k a_k,ch z_k^n."""
    n = y.shape[0]
    V = z[None, :] ** np.arange(n)[:, None]
    a, *_ = np.linalg.lstsq(V, y.astype(complex), rcond=None)
    return a                           # (poles, ch)


def _fit_modes(y, fs, order, fmin, fmax, min_rel_amplitude):
    z = _matrix_pencil(y, order)
    z = z[(np.abs(z) > 1e-3) & (np.abs(z) < 1.02)]     # growing or vanishing: not modes
    s = np.log(z) * fs
    amp = np.sqrt(np.sum(np.abs(_residues(y, z)) ** 2, axis=1))
    wn = np.abs(s)
    f = wn / (2 * math.pi)
    zeta = -s.real / np.where(wn > 0, wn, 1.0)
    keep = (s.imag > 1e-6) & (f >= fmin) & (f <= fmax) & (zeta > 0) & (zeta < 0.7)
    if not keep.any():
        return []
    top = amp[keep].max()
    out = [(float(fi), float(zi), float(ai)) for fi, zi, ai, k in zip(f, zeta, amp, keep)
           if k and ai >= min_rel_amplitude * top]
    return sorted(out)


def _cluster(estimates, rel_tol):
    """Group (f, zeta, amp, fit_index) by frequency; one group = one mode."""
    groups = []
    for e in sorted(estimates):
        for g in groups:
            if abs(e[0] - g["f"]) <= rel_tol * g["f"]:
                g["items"].append(e)
                g["f"] = float(np.median([i[0] for i in g["items"]]))
                break
        else:
            groups.append({"f": e[0], "items": [e]})
    return groups


def spectrum(y, fs, pad=8):
    """One-sided amplitude spectrum of each column (Hann, zero padded x pad):
    (freqs Hz, |Y| in the signal's unit)."""
    y = np.asarray(y, dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    n = y.shape[0]
    w = np.hanning(n)
    nfft = 1 << int(math.ceil(math.log2(n * pad)))
    Y = np.fft.rfft((y - y.mean(axis=0)) * w[:, None], nfft, axis=0)
    return np.fft.rfftfreq(nfft, 1 / fs), np.abs(Y) * 2 / w.sum()


def h1_coherence(u, y, fs, nperseg=512):
    """H1 = S_uy / S_uu and coherence of each output column against the excitation u."""
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    nper = min(nperseg, len(u))
    f, suu = signal.welch(u, fs, nperseg=nper)
    h, coh = [], []
    for c in range(y.shape[1]):
        _, suy = signal.csd(u, y[:, c], fs, nperseg=nper)
        _, cxy = signal.coherence(u, y[:, c], fs, nperseg=nper)
        h.append(suy / np.where(suu > 0, suu, np.inf))
        coh.append(cxy)
    return f, np.array(h).T, np.array(coh).T


def log_decrement(y, fs, f_hz, zeta_guess=0.05):
    """Damping ratio from the successive peaks of y band-passed around f_hz:
    delta = ln(x_k / x_{k+1}), zeta = delta / sqrt(4 pi^2 + delta^2)."""
    bw = max(0.3 * f_hz, 4 * zeta_guess * f_hz)
    lo, hi = max(f_hz - bw, 0.05), f_hz + bw
    sos = signal.butter(2, [lo, hi], btype="bandpass", fs=fs, output="sos")
    x = signal.sosfiltfilt(sos, y)
    skip = int(0.15 * len(x))          # filter edge transients
    x = x[skip:len(x) - skip]
    peaks, _ = signal.find_peaks(np.abs(x), distance=max(1, int(0.4 * fs / f_hz)))
    amps = np.abs(x[peaks])
    amps = amps[amps > 0]
    if len(amps) < 3:
        return None
    # half periods between |peaks|: fit ln amplitude linearly in peak index
    k = np.arange(len(amps))
    slope = np.polyfit(k, np.log(amps), 1)[0]
    delta = -2 * slope                 # per full period
    if delta <= 0:
        return None
    return float(delta / math.sqrt(4 * math.pi ** 2 + delta ** 2))


def identify(acc, fs, ring_start_s, excitation_v=None, fmin=0.3, fmax=20.0, fs_fit=50.0,
             orders=(8, 10, 12), min_rel_amplitude=0.03, max_modes=4,
             max_rel_spread=0.01, min_r2=0.8):
    """Identify the oscillatory modes from tip accelerations acc[n, ch] (m/s^2) at fs.

    ring_start_s: time (s from the first sample) from which the arm rings down freely.
    excitation_v: the known excitation on the same time base (for H1/coherence), or None.
    Returns {"modes": [{frequency_hz, damping_ratio, frequency_hz_std,
    damping_ratio_std, damped_frequency_hz, fits, amplitude, coherence, h1_magnitude,
    log_decrement_damping}], "spectrum": (f, |Y|), "fits": n, ...}.
    """
    acc = np.asarray(acc, dtype=float)
    if acc.ndim == 1:
        acc = acc[:, None]
    if not np.all(np.isfinite(acc)):
        raise ValueError("identify: the record contains non-finite samples")
    i0 = int(round(ring_start_s * fs))
    ring = acc[i0:]
    q = max(1, int(round(fs / fs_fit)))
    if ring.shape[0] // q < 3 * max(orders) + 4:
        raise ValueError(f"identify: ring-down too short ({ring.shape[0] / fs:.2f} s)")
    fsd = fs / q
    if fmax >= 0.45 * fsd:
        raise ValueError(f"identify: fmax {fmax} Hz too high for the fit rate {fsd} Hz")
    # zero-phase anti-alias low-pass at 0.4 fsd (FIR, linear phase), then pick phases
    taps = signal.firwin(8 * q + 1, 0.4 * fsd, fs=fs)
    filt = signal.filtfilt(taps, [1.0], ring - ring.mean(axis=0), axis=0)
    edge = 4 * q
    filt = filt[edge:len(filt) - edge]
    scale = np.std(filt, axis=0)
    scale[scale == 0] = 1.0
    filt = filt / scale
    estimates, nfits = [], 0
    for phase in range(q):
        yd = filt[phase::q]
        for order in orders:
            nfits += 1
            for f, z, a in _fit_modes(yd, fsd, order, fmin, fmax, min_rel_amplitude):
                estimates.append((f, z, a, nfits))
    # how much of the ring-down a modal model explains (noise alone: little)
    y0 = filt[::q]
    z0 = _matrix_pencil(y0, orders[len(orders) // 2])
    z0 = z0[(np.abs(z0) > 1e-3) & (np.abs(z0) < 1.02)]
    a0 = _residues(y0, z0)
    fit0 = ((z0[None, :] ** np.arange(y0.shape[0])[:, None]) @ a0).real
    r2 = float(1 - np.sum((y0 - fit0) ** 2) / np.sum(y0 ** 2))
    groups = _cluster(estimates, rel_tol=0.04) if r2 >= min_r2 else []
    # a mode must appear in most fits (spurious noise poles wander)
    modes = []
    for g in groups:
        items = {}
        for f, z, a, fit in g["items"]:
            if fit not in items or a > items[fit][2]:
                items[fit] = (f, z, a)
        if len(items) < 0.6 * nfits:
            continue
        fs_ = np.array([v[0] for v in items.values()])
        zs = np.array([v[1] for v in items.values()])
        # noise poles wander between fits; a mode of the arm does not
        if np.std(fs_) > max_rel_spread * np.median(fs_) or np.std(zs) > 0.3 * np.median(zs) + 0.005:
            continue
        amps = np.array([v[2] for v in items.values()])
        modes.append({"frequency_hz": float(np.median(fs_)),
                      "damping_ratio": float(np.median(zs)),
                      "frequency_hz_std": float(np.std(fs_, ddof=1)) if len(fs_) > 1 else 0.0,
                      "damping_ratio_std": float(np.std(zs, ddof=1)) if len(zs) > 1 else 0.0,
                      "amplitude": float(np.median(amps)), "fits": len(items)})
    modes.sort(key=lambda m: -m["amplitude"])
    modes = sorted(modes[:max_modes], key=lambda m: m["frequency_hz"])
    freqs, mag = spectrum(acc[i0:], fs)
    h1 = None
    if excitation_v is not None:
        h1 = h1_coherence(np.asarray(excitation_v, dtype=float), acc, fs,
                          nperseg=min(1024, acc.shape[0]))
    for m in modes:
        f, z = m["frequency_hz"], m["damping_ratio"]
        m["damped_frequency_hz"] = f * math.sqrt(max(0.0, 1 - z * z))
        best = int(np.argmax(np.std(acc[i0:], axis=0)))
        m["log_decrement_damping"] = log_decrement(acc[i0:, best], fs, m["damped_frequency_hz"], z)
        if h1 is not None:
            hf, hh, coh = h1
            k = int(np.argmin(np.abs(hf - m["damped_frequency_hz"])))
            m["h1_magnitude"] = [float(v) for v in np.abs(hh[k])]
            m["coherence"] = [float(v) for v in coh[k]]
    return {"modes": modes, "spectrum": (freqs, mag), "h1": h1, "fits": nfits,
            "fit_rate_hz": fsd, "fit_r2": r2, "ring_start_s": ring_start_s, "fs": fs}


def format_table(modes):
    """Plain-text table of identified modes."""
    lines = [f"{'mode':>4} {'f_n Hz':>9} {'+-':>7} {'zeta':>7} {'+-':>7} {'f_d Hz':>8} {'logdec zeta':>11}"]
    for i, m in enumerate(modes, 1):
        ld = m.get("log_decrement_damping")
        lines.append(f"{i:>4} {m['frequency_hz']:9.4f} {m['frequency_hz_std']:7.4f} "
                     f"{m['damping_ratio']:7.4f} {m['damping_ratio_std']:7.4f} "
                     f"{m['damped_frequency_hz']:8.4f} {('%.4f' % ld) if ld else '-':>11}")
    return "\n".join(lines)

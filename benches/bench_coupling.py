"""Benchmark of the hybrid coupling kernels (issue 5): 153 sleepers x 20 receivers, 2^18-sample pass-by.

Inputs are synthetic (this is a timing benchmark): random sleeper forces and
smooth analytic mobilities Y = j omega * 1e-9 exp(-j k d) exp(-eta k d / 2) / sqrt(d / 1 m)
(Rayleigh-like, c = 150 m/s, eta = 0.1) for receivers at 4..23 m from the
track centre line.  Timed: the rank-1 path including the 153 force FFTs
(``force_spectra`` + one ``receiver_psd(method="rank1")`` call for all receivers,
which reads the 6.4 GB of mobilities once), each the best of ``--repeat`` runs,
with the first (cold) run reported too; for comparison one call per receiver,
and the same mobilities stored sleeper-major.  The mobilities are generated
outside the timer (that is the ground model's job), frequency-major as
``hybrid.ground_mobilities`` returns them.  The full N x N path (``receiver_psd(method="full")``, which builds
S_FF from F and evaluates Y^H S_FF Y) is run on a subset of frequency bins
(every ``stride``-th bin) for all receivers, on both layouts (the faster
counts), and its time is extrapolated linearly in the number of bins.  Prints JSON.

Run: python3 benches/bench_coupling.py [--stride 256] [--repeat 3] [--workers N (default: the cores)]
[--receivers 20]
(needs about 15 GB of memory).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

from railvib import hybrid

N_SLEEPERS = 153
N_RECEIVERS = 20
N_TIME = 2**18
DT = 1.0e-4  # s: 10 kHz sampling, T = 26.2 s (the thesis' pass-by is 22.5 s)
SLEEPER_SPACING = 0.6  # m
WAVE_SPEED = 150.0  # m/s
LOSS = 0.1


def mobilities(f: np.ndarray, receiver_y: float, full_grid: bool = True) -> np.ndarray:
    """Synthetic smooth transfer mobilities (N_SLEEPERS, n_f), m/s/N (real at DC/Nyquist
    when ``f`` is the full rfft grid)."""
    x = (np.arange(N_SLEEPERS) - N_SLEEPERS // 2) * SLEEPER_SPACING
    d = np.sqrt(x**2 + receiver_y**2)[:, None]
    k = 2 * np.pi * f[None, :] / WAVE_SPEED
    y = (2j * np.pi * f[None, :] * 1e-9) * np.exp(-(1j + 0.5 * LOSS) * k * d) / np.sqrt(d)
    if full_grid:
        y[:, 0] = 0.0
        y[:, -1] = y[:, -1].real
    return y


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--stride", type=int, default=256, help="full N x N path on every stride-th bin")
    ap.add_argument("--workers", type=int, default=os.cpu_count(),
                    help="threads of the force FFTs and of the rank-1 sum")
    ap.add_argument("--repeat", type=int, default=3, help="best of N runs of the rank-1 timings")
    ap.add_argument("--fmax", type=float, default=250.0, help="also time the rank-1 kernel on 0..fmax Hz")
    ap.add_argument("--receivers", type=int, default=N_RECEIVERS,
                    help="receivers (fewer for a quick check: memory grows with them)")
    args = ap.parse_args()
    n_receivers = args.receivers
    rng = np.random.default_rng(1)
    time_axis = np.arange(N_TIME) * DT
    forces = 1e4 + 2e3 * rng.standard_normal((N_SLEEPERS, N_TIME))
    receivers_y = np.linspace(4.0, 23.0, n_receivers)
    T = hybrid.record_duration(time_axis)

    # --- rank-1 path, including the FFTs ---------------------------------
    # Each timing is the best of --repeat runs (the first run in a process
    # also pays for mapping fresh memory; it is reported as "cold").
    t_fft = t_fft_cold = np.inf
    for rep in range(args.repeat):
        F = None
        t0 = time.perf_counter()
        f, F = hybrid.force_spectra(time_axis, forces, n_fft=N_TIME, workers=args.workers)
        dt_fft = time.perf_counter() - t0
        t_fft_cold = dt_fft if rep == 0 else t_fft_cold
        t_fft = min(t_fft, dt_fft)
    # Mobilities stored frequency-major, as hybrid.ground_mobilities returns
    # them (the ground is evaluated per frequency for all sleepers): the
    # logical (R, N, n_f) array is a transposed view of (n_f, R, N).
    t1 = time.perf_counter()
    Y_store = np.empty((f.size, n_receivers, N_SLEEPERS), dtype=complex)  # 6.4 GB for 20
    for r, yr in enumerate(receivers_y):
        Y_store[:, r, :] = mobilities(f, yr).T
    Y_all = Y_store.transpose(1, 2, 0)
    t_mob = time.perf_counter() - t1

    def best_of(fn):
        best = cold = np.inf
        for rep in range(args.repeat):
            t1 = time.perf_counter()
            result = fn()
            dt = time.perf_counter() - t1
            cold = dt if rep == 0 else cold
            best = min(best, dt)
        return best, cold, result

    t_kernel, t_kernel_cold, psd = best_of(
        lambda: hybrid.receiver_psd(F, Y_all, T, method="rank1", workers=args.workers))
    # The same, one call per receiver.
    t1 = time.perf_counter()
    for r in range(n_receivers):
        hybrid.receiver_psd(F, Y_all[r], T, method="rank1", workers=args.workers)
    t_kernel_per_receiver = time.perf_counter() - t1
    # The same mobilities stored sleeper-major (each sleeper's spectrum contiguous).
    Y_sleeper_major = np.ascontiguousarray(Y_all)
    t_kernel_sleeper_major, _, psd_sm = best_of(
        lambda: hybrid.receiver_psd(F, Y_sleeper_major, T, method="rank1", workers=args.workers))
    layouts_rel_diff = float(np.max(np.abs(psd_sm - psd) / np.max(psd, axis=-1, keepdims=True)))
    del Y_sleeper_major, psd_sm
    t_rank1 = t_fft + t_kernel

    # --- full N x N path on a subset of bins, extrapolated ----------------
    sel = np.arange(1, f.size - 1, args.stride)  # interior bins
    Fs = F[:, sel]
    Ys = np.stack([mobilities(f[sel], yr, full_grid=False) for yr in receivers_y])  # (R, N, n_sub)
    # The N x N path on both layouts; the faster one counts.
    Ys_fm = np.ascontiguousarray(np.transpose(Ys, (2, 0, 1))).transpose(1, 2, 0)
    t_full_by_layout = {}
    for name, Yl in (("sleeper_major", Ys), ("frequency_major", Ys_fm)):
        t_full_by_layout[name] = np.inf
        for _ in range(3):  # best of 3 (shared machine)
            t1 = time.perf_counter()
            psd_full = hybrid.receiver_psd(Fs, Yl, T, method="full")
            t_full_by_layout[name] = min(t_full_by_layout[name], time.perf_counter() - t1)
    t_full_sub = min(t_full_by_layout.values())
    # one receiver alone (S_FF cannot be shared between receivers)
    t_full_one = np.inf
    t_rank1_one = np.inf
    for _ in range(3):
        t1 = time.perf_counter()
        hybrid.receiver_psd(Fs, Ys[0], T, method="full")
        t_full_one = min(t_full_one, time.perf_counter() - t1)
        t1 = time.perf_counter()
        hybrid.receiver_psd(Fs, Ys[0], T, method="rank1")
        t_rank1_one = min(t_rank1_one, time.perf_counter() - t1)
    psd_rank1_sub = hybrid.receiver_psd(Fs, Ys, T, method="rank1")
    rel_diff = float(np.max(np.abs(psd_full - psd_rank1_sub) / np.max(psd_rank1_sub, axis=-1, keepdims=True)))
    agree_with_main = float(np.max(np.abs(psd_rank1_sub - psd[:, sel]) / np.max(psd[:, sel], axis=-1, keepdims=True)))
    t_full_kernel = t_full_sub * f.size / sel.size

    # --- band-limited rank-1 (0..fmax Hz), all receivers at once ---------
    k_max = int(np.searchsorted(f, args.fmax, side="right"))
    Yb = np.stack([mobilities(f[:k_max], yr, full_grid=False) for yr in receivers_y])
    t1 = time.perf_counter()
    hybrid.receiver_psd(F[:, :k_max], Yb, T, method="rank1")
    t_band = time.perf_counter() - t1
    t_full = t_fft + t_full_kernel

    out = {
        "benchmark": "hybrid coupling, rank-1 vs full N x N",
        "inputs": "synthetic: random forces, smooth analytic mobilities (timing only)",
        "n_sleepers": N_SLEEPERS,
        "n_receivers": n_receivers,
        "n_time": N_TIME,
        "n_frequencies": int(f.size),
        "rank1_seconds_total_including_fft": round(t_rank1, 3),
        "rank1_seconds_fft": round(t_fft, 3),
        "rank1_seconds_kernel": round(t_kernel, 3),
        "rank1_seconds_fft_cold": round(t_fft_cold, 3),
        "rank1_seconds_kernel_cold": round(t_kernel_cold, 3),
        "rank1_seconds_kernel_one_call_per_receiver": round(t_kernel_per_receiver, 3),
        "rank1_seconds_kernel_sleeper_major_mobilities": round(t_kernel_sleeper_major, 3),
        "rank1_max_rel_difference_between_layouts": layouts_rel_diff,
        "full_seconds_subset_by_layout": {k: round(val, 4) for k, val in t_full_by_layout.items()},
        "rank1_kernel_mobility_gigabytes": round(Y_all.nbytes / 1e9, 2),
        "rank1_kernel_effective_read_gb_per_s": round((Y_all.nbytes + F.nbytes) / t_kernel / 1e9, 1),
        "timing": f"rank-1: best of {args.repeat} runs; full: best of 3 on the subset",
        "target_rank1_seconds": 2.0,
        "mobility_generation_seconds_untimed": round(t_mob, 3),
        "rank1_band_fmax_hz": args.fmax,
        "rank1_band_bins": k_max,
        "rank1_band_seconds_kernel": round(t_band, 4),
        "rank1_band_seconds_total_including_fft": round(t_band + t_fft, 3),
        "fft_workers": args.workers,
        "full_subset_bins": int(sel.size),
        "full_subset_stride": args.stride,
        "full_seconds_subset": round(t_full_sub, 4),
        "full_seconds_kernel_extrapolated": round(t_full_kernel, 2),
        "full_seconds_total_including_fft_extrapolated": round(t_full, 2),
        "ratio_full_over_rank1_kernel": round(t_full_kernel / t_kernel, 1),
        "ratio_full_over_rank1_single_receiver_subset": round(t_full_one / t_rank1_one, 1),
        "ratio_full_over_rank1_including_fft": round(t_full / t_rank1, 1),
        "target_ratio": 100.0,
        "max_rel_difference_full_vs_rank1": rel_diff,
        "max_rel_difference_subset_vs_full_grid_rank1": agree_with_main,
        "python": platform.python_version(),
        "numpy": np.__version__,
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()

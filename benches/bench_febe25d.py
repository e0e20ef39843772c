"""Benchmark of the FE-BE tunnel model (issue 17, Performance): the CONVURT
tunnel in a half-space over the 97 x 512 (f, k) grid, under 5 minutes on 2 cores?

Workload: `railvib.presets.convurt_tunnel` (cast-iron lining, external radius
1.953 m, axis 28 m deep in the deep London clay, cs = 220 m/s).  97
log-spaced frequencies 1-200 Hz, 512 wavenumbers over +-10 rad/m solved for
k >= 0 (257 values, the +-k symmetry).  Meshes:

- ``convurt_default_mesh``: the preset's default (32 elements around, 0.5 m
  surface elements over 60 m); it fails the mesh rule at 200 Hz;
- ``convurt_mesh_rule_200Hz``: one mesh meeting the rule at 200 Hz (element
  length <= shear wavelength / 3, i.e. 6 nodes per wavelength with quadratic
  elements, thesis eq. 4.1: 0.367 m; 34 elements around), for all frequencies;
- ``convurt_mesh_per_band``: a mesh per frequency band, each meeting the rule
  at its band's top frequency (coarser surface elements and >= 24 elements
  around the lining at the low frequencies).

Each with the mirror symmetry about y = 0 (the model is symmetric and the
vertical load at the invert excites only the symmetric part: one system of
about half the size) and without it (the full system).  Measured on a subset
(stated in the JSON: a few frequencies per band, every n-th wavenumber) and
extrapolated linearly in the number of (f, k) pairs of each band, from the
CPU time (the machine may be shared: the CPU time over 2 cores is what an
unloaded 2-core machine would take; the load average is reported with each
measurement).  Per pair: the assembly (BE integrals, sparse FE condensation,
fill, the mirror reduction) and the dense LU solve.

The dense solve, faer (sequential, one (f, k) pair per core, as the solver
runs it) against LAPACK on the same matrix (the assembled FE-BE system of
one pair, full and mirror-reduced, from `railvib._core.febe25d_system_matrix`):
`scipy.linalg.lu_factor` + `lu_solve` and `numpy.linalg.solve`, each with
LAPACK's default threads and with one thread (a fresh interpreter with the
BLAS thread variables set to 1), best of 3, wall and CPU time.  The LU's
FLOP rate of faer at that size gives the floor of the whole grid's time.

Run: PYTHONPATH=... python3 benches/bench_febe25d.py [out.json]
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from _common import emit, lu_flops  # noqa: E402  (benches/_common.py)

from railvib import _core
from railvib import presets

F_MAX_RULE = 200.0  # Hz: the frequency at which the fine mesh meets the mesh rule
NODES_PER_WAVELENGTH = 6.0  # railvib.ground.bem25d.MIN_NODES_PER_WAVELENGTH (quadratic elements)


def load():
    return round(os.getloadavg()[0], 2)


def mesh_report(model, f_rule=F_MAX_RULE):
    """Sizes and the mesh rule at ``f_rule`` Hz: shear wavelength / element length
    (>= 3 meets the rule: 6 nodes per wavelength)."""
    ms = model.mesh
    lam = model.slowest_shear_speed / f_rule
    ends = ms.nodes[ms.elements[:, 2]] - ms.nodes[ms.elements[:, 0]]
    lengths = np.hypot(ends[:, 0], ends[:, 1])
    on_tunnel = np.array([all(int(n) in {b for _, b in model.interface} for n in el) for el in ms.elements])
    out = {
        "fe_nodes": int(model.section.nodes.shape[0]),
        "fe_elements": len(model.section.elements),
        "be_nodes": int(ms.nodes.shape[0]),
        "be_elements": int(ms.elements.shape[0]),
        "be_elements_on_tunnel": int(on_tunnel.sum()),
        "rule_frequency_Hz": f_rule,
        "shear_wavelength_at_rule_frequency_m": lam,
    }
    for name, sel in (("tunnel", on_tunnel), ("surface", ~on_tunnel)):
        le = float(lengths[sel].max())
        out[f"{name}_element_length_m"] = le
        out[f"{name}_wavelengths_per_element_inverse"] = lam / le
        out[f"{name}_meets_rule"] = bool(lam / le >= NODES_PER_WAVELENGTH / 2 - 1e-9)
    return out


def solve_subset(model, f_sub, k_sub, mirror_symmetry):
    outs = model._outputs(np.array([0.0, 10.0, 20.0]), np.zeros(3))
    l0 = load()
    c0, t0 = time.process_time(), time.perf_counter()
    _, info = model._solve(f_sub, [k_sub] * f_sub.size, outs, [("fe", model.load_node, 2)], mirror_symmetry)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return info, wall, cpu, [l0, load()]


def system_matrix(model, f, k, parity=0):
    from railvib.ground.bem25d import core_mesh
    ke = model._edge_wavenumbers(np.array([f]))
    edge = None if ke is None else (float(ke[0].real), float(ke[0].imag))
    return _core.febe25d_system_matrix(
        model.section.core, core_mesh(model.mesh, model.materials, model.boundary_conditions),
        list(model.interface), [(model.load_node, 2)], f, k, edge, 3, parity)


LAPACK_CODE = """
import json, sys, time
import numpy as np, scipy.linalg as sl
a = np.load(sys.argv[1]); b = np.load(sys.argv[2])
res = {}
for name, run in (("scipy_lu_factor_lu_solve", lambda: sl.lu_solve(sl.lu_factor(a), b)),
                  ("numpy_linalg_solve", lambda: np.linalg.solve(a, b))):
    wall = cpu = 1e300
    for _ in range(3):
        c0, t0 = time.process_time(), time.perf_counter()
        run()
        wall, cpu = min(wall, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
    x = run()
    res[name] = {"wall_s": wall, "cpu_s": cpu,
                 "relative_residual": float(np.linalg.norm(a @ x - b) / np.linalg.norm(b))}
print(json.dumps(res))
"""


def lapack_times(a, b, single_thread):
    env = dict(os.environ)
    if single_thread:
        env.update(OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    with tempfile.TemporaryDirectory() as tmp:
        pa, pb = os.path.join(tmp, "a.npy"), os.path.join(tmp, "b.npy")
        np.save(pa, a)
        np.save(pb, b)
        l0 = load()
        res = subprocess.run([sys.executable, "-c", LAPACK_CODE, pa, pb], env=env, capture_output=True,
                             text=True, check=True)
    out = json.loads(res.stdout)
    out["load_average_1min_before_after"] = [l0, load()]
    return out


def faer_vs_lapack(model, matrix_pair, parity):
    """faer's LU (sequential) against LAPACK's on the same system (full: parity 0, or the
    mirror-reduced one of parity +1)."""
    l0 = load()
    a, b, faer_wall, faer_cpu = system_matrix(model, *matrix_pair, parity=parity)
    faer_load = [l0, load()]
    lap_default = lapack_times(a, b, single_thread=False)
    lap_one = lapack_times(a, b, single_thread=True)
    n = a.shape[0]
    return {
        "parity": parity,
        "n": n,
        "lu_matrix_pair_f_Hz_k_rad_per_m": list(matrix_pair),
        "lu_flops": lu_flops(n),
        "faer_sequential": {"wall_s": faer_wall, "cpu_s": faer_cpu, "gflops_by_cpu": lu_flops(n) / faer_cpu / 1e9,
                            "load_average_1min_before_after": faer_load},
        "lapack_default_threads": lap_default,
        "lapack_single_thread": lap_one,
        "faer_vs_lapack_single_thread_cpu": lap_one["scipy_lu_factor_lu_solve"]["cpu_s"] / faer_cpu,
    }


def band_subset(f_band, k_pos, f_count, k_step):
    """Up to ``f_count`` frequencies of a band, spread over it (its top one included: the
    largest k range of propagating waves), and every ``k_step``-th wavenumber."""
    idx = np.unique(np.linspace(f_band.size - 1, 0, f_count).round().astype(int))
    return f_band[idx], k_pos[::k_step]


def time_band(model, f_band, k_pos, f_count, k_step, mirror_symmetry):
    """The subset's CPU time per pair, extrapolated to the band's pairs."""
    f_sub, k_sub = band_subset(f_band, k_pos, f_count, k_step)
    info, wall, cpu, loads = solve_subset(model, f_sub, k_sub, mirror_symmetry)
    pairs = f_sub.size * k_sub.size
    pairs_band = f_band.size * k_pos.size
    per = {k: info[k] / info["pairs"] for k in ("assembly_seconds", "be_integral_seconds",
                                                 "fe_condensation_seconds", "solve_seconds")}
    return {
        "mirror_symmetry": mirror_symmetry,
        "mirror_symmetric_model": info["mirror_symmetric"],
        "full_system_size": info["full_system_size"],
        "solved_system_sizes": info["solved_system_sizes"],
        "condensed_fe_dofs": info["condensed_fe_dofs"],
        "subset": f"{f_sub.size} of the band's {f_band.size} frequencies ({', '.join(f'{f:.1f}' for f in f_sub)} Hz) "
                  f"x every {k_step}th of the {k_pos.size} wavenumbers k >= 0 ({k_sub.size}): {pairs} pairs",
        "subset_wall_s": wall,
        "subset_cpu_s": cpu,
        "load_average_1min_before_after": loads,
        # per pair, summed over the threads (wall time of each pair's work;
        # inflated on a loaded machine, see the CPU extrapolation)
        "per_pair_assembly_s": per["assembly_seconds"],
        "per_pair_be_integrals_s": per["be_integral_seconds"],
        "per_pair_fe_condensation_s": per["fe_condensation_seconds"],
        "per_pair_solve_s": per["solve_seconds"],
        "cpu_per_pair_s": cpu / pairs,
        "band_pairs": int(pairs_band),
        "extrapolated_band_cpu_s": cpu / pairs * pairs_band,
    }


def run_case(name, bands, f_all, k_all, f_count, k_step, symmetries=(True, False)):
    """``bands``: [(f_low, f_high, model)], the frequencies f_low < f <= f_high solved with
    ``model``."""
    k_pos = np.unique(np.abs(k_all))
    out = {"case": name, "bands": [], "target_s": 300.0}
    for sym in symmetries:
        total = 0.0
        for lo, hi, model in bands:
            f_band = f_all[(f_all > lo) & (f_all <= hi)]
            r = time_band(model, f_band, k_pos, f_count, k_step, sym)
            r["band_Hz"] = [lo, hi]
            if sym:
                r["mesh"] = mesh_report(model, hi)
            out["bands"].append(r)
            total += r["extrapolated_band_cpu_s"]
        key = "with_mirror_symmetry" if sym else "without_mirror_symmetry"
        out[f"extrapolated_full_cpu_s_{key}"] = total
        out[f"extrapolated_full_wall_s_on_2_cores_{key}"] = total / 2.0
        out[f"meets_target_on_2_cores_{key}"] = bool(total / 2.0 <= 300.0)
    out["full_pairs"] = int(f_all.size * k_pos.size)
    return out


def band_model(f_top):
    """The CONVURT preset meshed for the band up to ``f_top`` Hz: elements of at most a
    third of the shear wavelength at f_top on the surface and around the lining (at
    least the generator's 24 around; on the surface at most 60 m / 16, so that the
    meshed width keeps 16 elements at the lowest frequencies)."""
    from railvib.ground.febe_sections import MIN_ELEMENTS_AROUND
    le = presets.convurt_tunnel_soil().cs / f_top / (NODES_PER_WAVELENGTH / 2)
    n_around = max(MIN_ELEMENTS_AROUND, int(np.ceil(2 * np.pi * 1.953 / le)))
    return presets.convurt_tunnel(n_around=n_around, surface_element_length=min(le, 60.0 / 16))


#: frequency bands (Hz) of the mesh-per-band case: the band's top frequency sets its mesh
BANDS = (12.5, 25.0, 50.0, 100.0, F_MAX_RULE)


def main():
    f_all = np.geomspace(1.0, F_MAX_RULE, 97)
    k_all = np.linspace(-10.0, 10.0, 512, endpoint=False)
    default = presets.convurt_tunnel()
    # 6 nodes per shear wavelength at 200 Hz: element length <= 220 / 200 / 3 = 0.367 m
    rule = presets.convurt_tunnel(n_around=34, surface_element_length=0.36)
    per_band = [(lo, hi, band_model(hi)) for lo, hi in zip((0.0,) + BANDS[:-1], BANDS)]
    whole = [(0.0, F_MAX_RULE, rule)]
    lu_full = faer_vs_lapack(rule, (100.0, 1.0), 0)
    lu_half = faer_vs_lapack(rule, (100.0, 1.0), 1)
    cases = [
        run_case("convurt_mesh_per_band", per_band, f_all, k_all, 2, 16),
        run_case("convurt_mesh_rule_200Hz", whole, f_all, k_all, 4, 32),
        run_case("convurt_default_mesh", [(0.0, F_MAX_RULE, default)], f_all, k_all, 4, 32, (True,)),
    ]
    # the floor set by the LU alone: faer's FLOP rate (sequential, at the reduced size of
    # the 200 Hz mesh) over the LU FLOPs of every pair of the mesh-per-band case
    rate = lu_half["faer_sequential"]["gflops_by_cpu"] * 1e9
    band_runs = [b for b in cases[0]["bands"] if b["mirror_symmetry"]]
    flops = sum(b["band_pairs"] * sum(lu_flops(m) for m in b["solved_system_sizes"]) for b in band_runs)
    out = {
        "cpu_count": os.cpu_count(),
        "note": "per_pair_* are wall times per pair (summed over threads); on a shared machine use the CPU "
                "extrapolation (the subsets are extrapolated linearly in the pairs of each band, not the "
                "full grid run). LAPACK in a fresh interpreter on the same matrix (saved to .npy).",
        "lu_full_system": lu_full,
        "lu_mirror_reduced_system": lu_half,
        "lu_floor_mesh_per_band": {
            "lu_flops_all_pairs": flops,
            "faer_gflops_sequential": rate / 1e9,
            "lu_only_wall_s_on_2_cores": flops / rate / 2.0,
        },
        "cases": cases,
    }
    emit(out)


if __name__ == "__main__":
    main()

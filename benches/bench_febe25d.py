"""Benchmark of the FE-BE tunnel model (issue 17, Performance): the CONVURT
tunnel in a half-space over the 97 x 512 (f, k) grid.

Workload: `railvib.presets.convurt_tunnel` (cast-iron lining, external radius
1.953 m, axis 28 m deep in the deep London clay, cs = 220 m/s), in two
meshes: the preset's default (32 elements around, 0.5 m surface elements
over 60 m) and one that meets the mesh rule at 200 Hz (element length <=
shear wavelength / 3, i.e. 6 nodes per wavelength with quadratic elements,
thesis eq. 4.1: 0.367 m).  97 log-spaced frequencies 1-200 Hz, 512
wavenumbers over +-10 rad/m solved for k >= 0 (257 values, the +-k
symmetry).

Measured on a subset (every n-th frequency and wavenumber, stated in the
JSON) and extrapolated linearly in the number of (f, k) pairs, from the
wall time and from the CPU time (the machine may be shared: the CPU time
over 2 cores is what an unloaded 2-core machine would take; the load average
is reported with each measurement).  Per pair: the assembly (BE integrals,
sparse FE condensation, fill) and the dense solve.

The dense solve, faer (sequential, one (f, k) pair per core, as the solver
runs it) against LAPACK on the same matrix (the assembled FE-BE system of
one pair, from `railvib._core.febe25d_system_matrix`):
`scipy.linalg.lu_factor` + `lu_solve` and `numpy.linalg.solve`, each with
LAPACK's default threads and with one thread (a fresh interpreter with the
BLAS thread variables set to 1), best of 3, wall and CPU time.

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


def mesh_report(model):
    """Sizes and the mesh rule at 200 Hz: shear wavelength / element length
    (>= 3 meets the rule: 6 nodes per wavelength)."""
    ms = model.mesh
    lam = model.slowest_shear_speed / F_MAX_RULE
    ends = ms.nodes[ms.elements[:, 2]] - ms.nodes[ms.elements[:, 0]]
    lengths = np.hypot(ends[:, 0], ends[:, 1])
    on_tunnel = np.array([all(int(n) in {b for _, b in model.interface} for n in el) for el in ms.elements])
    out = {
        "fe_nodes": int(model.section.nodes.shape[0]),
        "fe_elements": len(model.section.elements),
        "be_nodes": int(ms.nodes.shape[0]),
        "be_elements": int(ms.elements.shape[0]),
        "be_elements_on_tunnel": int(on_tunnel.sum()),
        "shear_wavelength_at_200Hz_m": lam,
    }
    for name, sel in (("tunnel", on_tunnel), ("surface", ~on_tunnel)):
        le = float(lengths[sel].max())
        out[f"{name}_element_length_m"] = le
        out[f"{name}_wavelength_per_element_at_200Hz"] = lam / le
        out[f"{name}_meets_rule_at_200Hz"] = bool(lam / le >= NODES_PER_WAVELENGTH / 2 - 1e-9)
    return out


def solve_subset(model, f_sub, k_sub):
    outs = model._outputs(np.array([0.0, 10.0, 20.0]), np.zeros(3))
    l0 = load()
    c0, t0 = time.process_time(), time.perf_counter()
    _, info = model._solve(f_sub, [k_sub] * f_sub.size, outs, [("fe", model.load_node, 2)])
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return info, wall, cpu, [l0, load()]


def system_matrix(model, f, k):
    from railvib.ground.bem25d import core_mesh
    ke = model._edge_wavenumbers(np.array([f]))
    edge = None if ke is None else (float(ke[0].real), float(ke[0].imag))
    return _core.febe25d_system_matrix(
        model.section.core, core_mesh(model.mesh, model.materials, model.boundary_conditions),
        list(model.interface), [(model.load_node, 2)], f, k, edge, 3)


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



def run_case(name, model, f_all, k_all, f_step, k_step, matrix_pair):
    f_sub = f_all[::f_step]
    k_pos = k_all[k_all >= 0]
    k_sub = k_pos[::k_step]
    pairs = f_sub.size * k_sub.size
    pairs_full = f_all.size * np.unique(np.abs(k_all)).size
    info, wall, cpu, loads = solve_subset(model, f_sub, k_sub)
    n = info["system_size"]
    per = {k: info[k] / info["pairs"] for k in ("assembly_seconds", "be_integral_seconds",
                                                 "fe_condensation_seconds", "solve_seconds")}
    full_cpu_2 = cpu / pairs * pairs_full / 2.0
    l0 = load()
    a, b, faer_wall, faer_cpu = system_matrix(model, *matrix_pair)
    faer_load = [l0, load()]
    lap_default = lapack_times(a, b, single_thread=False)
    lap_one = lapack_times(a, b, single_thread=True)
    return {
        "case": name,
        "mesh": mesh_report(model),
        "dense_system_size": n,
        "condensed_fe_dofs": info["condensed_fe_dofs"],
        "subset": f"every {f_step}th of {f_all.size} frequencies, every {k_step}th of the "
                  f"{k_pos.size} wavenumbers k >= 0: {f_sub.size} x {k_sub.size} = {pairs} pairs",
        "subset_wall_s": wall,
        "subset_cpu_s": cpu,
        "load_average_1min_before_after": loads,
        # per pair, summed over the threads (wall time of each pair's work;
        # inflated on a loaded machine, see the CPU extrapolation)
        "per_pair_assembly_s": per["assembly_seconds"],
        "per_pair_be_integrals_s": per["be_integral_seconds"],
        "per_pair_fe_condensation_s": per["fe_condensation_seconds"],
        "per_pair_solve_s": per["solve_seconds"],
        "full_pairs": int(pairs_full),
        "extrapolated_full_wall_s": wall / pairs * pairs_full,
        "extrapolated_full_cpu_s_on_2_cores": full_cpu_2,
        "target_s": 300.0,
        "meets_target_by_cpu_on_2_cores": bool(full_cpu_2 <= 300.0),
        "lu_matrix_pair_f_Hz_k_rad_per_m": list(matrix_pair),
        "lu_faer_sequential": {"wall_s": faer_wall, "cpu_s": faer_cpu, "gflops_by_cpu": lu_flops(n) / faer_cpu / 1e9,
                               "load_average_1min_before_after": faer_load},
        "lu_lapack_default_threads": lap_default,
        "lu_lapack_single_thread": lap_one,
        "lu_faer_vs_lapack_single_thread_cpu": lap_one["scipy_lu_factor_lu_solve"]["cpu_s"] / faer_cpu,
    }


def main():
    f_all = np.geomspace(1.0, F_MAX_RULE, 97)
    k_all = np.linspace(-10.0, 10.0, 512, endpoint=False)
    default = presets.convurt_tunnel()
    # 6 nodes per shear wavelength at 200 Hz: element length <= 220 / 200 / 3 = 0.367 m
    rule = presets.convurt_tunnel(n_around=34, surface_element_length=0.36)
    out = {
        "cpu_count": os.cpu_count(),
        "note": "per_pair_* are wall times per pair (summed over threads); on a shared machine use the CPU "
                "extrapolation. LAPACK in a fresh interpreter on the same matrix (saved to .npy).",
        "cases": [
            run_case("convurt_default_mesh", default, f_all, k_all, 32, 64, (100.0, 1.0)),
            run_case("convurt_mesh_rule_200Hz", rule, f_all, k_all, 32, 64, (100.0, 1.0)),
        ],
    }
    emit(out)


if __name__ == "__main__":
    main()

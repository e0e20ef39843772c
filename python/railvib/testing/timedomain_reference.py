"""Plain NumPy/SciPy reference implementation of the railvib time-domain model.

The same model as :func:`railvib.timedomain.simulate` (same discretisation,
Newmark scheme, Hertz contact law, static start), written independently and
plainly: the track matrices are assembled here with NumPy/SciPy (not by the
Rust core), the effective track matrix is LU-factorised once with
``scipy.sparse.linalg.splu``, and every step solves it for the free response
and for the unit loads at the current wheel positions (n_wheels + 1 right-hand
sides), then runs Newton on the contact forces in NumPy.  Used by
tests/test_timedomain.py (agreement) and benches/bench_timedomain.py (speed);
a verification reference, not a modelling API.

Supports what those need: explicit rail profile ``(x, r)`` (no wheel
roughness, no joint, no bump stops), straight track with a constant contact table.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from railvib import timedomain as td
from railvib.vehicle import GRAVITY


def _beam_k(le, ei):
    c = ei / le**3
    return c * np.array([[12, 6 * le, -12, 6 * le], [6 * le, 4 * le**2, -6 * le, 2 * le**2],
                         [-12, -6 * le, 12, -6 * le], [6 * le, 2 * le**2, -6 * le, 4 * le**2]])


def _beam_m(le, m):
    c = m * le / 420.0
    return c * np.array([[156, 22 * le, 54, -13 * le], [22 * le, 4 * le**2, 13 * le, -3 * le**2],
                         [54, 13 * le, 156, -22 * le], [-13 * le, -3 * le**2, -22 * le, 4 * le**2]])


def _hermite(xi, le):
    return np.array([1 - 3 * xi**2 + 2 * xi**3, le * (xi - 2 * xi**2 + xi**3),
                     3 * xi**2 - 2 * xi**3, le * (xi**3 - xi**2)])


def reference_simulate(train, track, speed, duration, dt=1e-4, roughness=None, track_length=None,
                       element_length=None, margin=td.DEFAULT_MARGIN, contact_damping_ratio=0.02,
                       damping_reference_frequency=63.0, beta=0.25, gamma=0.5, tol=1e-9):
    spacing = track.sleeper_spacing
    le = 0.5 * spacing if element_length is None else element_length
    offsets = train.axle_offsets
    span = train.axle_span
    front_gap = -offsets.max()
    if track_length is None:
        track_length = span + 2 * margin + speed * duration
    length = math.ceil(track_length / spacing - 1e-9) * spacing
    front = margin + span + front_gap
    x0 = front + offsets
    n_el = int(round(length / le))
    n_nodes = n_el + 1
    per = int(round(spacing / le))
    sleeper_nodes = np.arange(0, n_nodes, per)
    rigid = math.isinf(track.pad.stiffness)
    n_s = sleeper_nodes.size
    n_t = 2 * n_nodes + (0 if rigid else n_s)
    w_ref = 2 * math.pi * damping_reference_frequency
    rows, cols, kv, mv, cv = [], [], [], [], []

    def add(i, j, k=0.0, m=0.0, c=0.0):
        rows.append(i)
        cols.append(j)
        kv.append(k)
        mv.append(m)
        cv.append(c)

    ke = _beam_k(le, track.rail.bending_stiffness)
    me = _beam_m(le, track.rail.mass_per_length)
    eta_r = track.rail.loss_factor
    for e in range(n_el):
        d = [2 * e, 2 * e + 1, 2 * e + 2, 2 * e + 3]
        for a in range(4):
            for b in range(4):
                add(d[a], d[b], ke[a, b], me[a, b], eta_r * ke[a, b] / w_ref)
    kb = track.support.stiffness
    cb = track.support.loss_factor * kb / w_ref
    sleeper_dof_list: list[int] = []
    for i_sleeper, node in enumerate(sleeper_nodes):
        if rigid:
            dof = int(2 * node)
        else:
            dof = 2 * n_nodes + i_sleeper
            kp = track.pad.stiffness
            cp = track.pad.loss_factor * kp / w_ref
            for i, j, sgn in ((2 * node, 2 * node, 1), (dof, dof, 1), (2 * node, dof, -1), (dof, 2 * node, -1)):
                add(i, j, sgn * kp, 0.0, sgn * cp)
        add(dof, dof, kb, track.sleeper.mass, cb)
        sleeper_dof_list.append(dof)
    sleeper_dof = np.array(sleeper_dof_list)
    shape = (n_t, n_t)
    K = sp.csc_matrix((kv, (rows, cols)), shape=shape)
    M = sp.csc_matrix((mv, (rows, cols)), shape=shape)
    C = sp.csc_matrix((cv, (rows, cols)), shape=shape)

    # Vehicle (per rail).
    share = 1.0 / track.rails
    n_c = len(train.cars)
    n_v = 10 * n_c
    Mv = np.zeros(n_v)
    Kv = np.zeros((n_v, n_v))
    Cv = np.zeros((n_v, n_v))
    gv = np.zeros(n_v)
    wheel_dof_list: list[int] = []
    for c, car in enumerate(train.cars):
        o = 10 * c
        Mv[o], Mv[o + 1] = share * car.body_mass, share * car.body_pitch_inertia
        gv[o] = share * car.body_mass * GRAVITY
        for b in range(2):
            zb, tb = o + 2 + 2 * b, o + 3 + 2 * b
            bx = (0.5 if b == 0 else -0.5) * car.bogie_spacing
            Mv[zb], Mv[tb] = share * car.bogie_frame_mass, share * car.bogie_pitch_inertia
            gv[zb] = share * car.bogie_frame_mass * GRAVITY
            vec = np.zeros(n_v)
            vec[[o, o + 1, zb]] = [1.0, bx, -1.0]
            Kv += share * car.secondary.stiffness * np.outer(vec, vec)
            Cv += share * car.secondary.damping * np.outer(vec, vec)
            for w in range(2):
                zw = o + 6 + 2 * b + w
                ax = (0.5 if w == 0 else -0.5) * car.axle_spacing
                Mv[zw] = share * car.wheelset.mass
                gv[zw] = share * car.wheelset.mass * GRAVITY
                vec = np.zeros(n_v)
                vec[[zb, tb, zw]] = [1.0, ax, -1.0]
                Kv += share * car.primary.stiffness * np.outer(vec, vec)
                Cv += share * car.primary.damping * np.outer(vec, vec)
                wheel_dof_list.append(zw)
    wheel_dof = np.array(wheel_dof_list)
    n_w = wheel_dof.size
    free = np.setdiff1d(np.arange(n_v), wheel_dof)

    # Rail profile on the same uniform grid as the engine.
    if roughness is not None:
        xr, rr = roughness
        ds = min(0.005, float(np.min(np.diff(xr))))
        grid = np.arange(0.0, length + 2 * ds, ds)
        vals = np.interp(grid, xr, rr, left=0.0, right=0.0)
        profile = lambda x: np.interp(x, grid, vals, left=0.0, right=0.0)
    else:
        profile = lambda x: np.zeros_like(x)

    table = td.contact_table(train.cars[0].wheelset.radius)
    c_h = float(table.c_h[0, 0])

    def shape_at(x):
        e = np.minimum(np.floor(x / le).astype(int), n_el - 1)
        xi = (x - e * le) / le
        return e, _hermite(xi, le).T  # (n_w, 4)

    def load_matrix(x):
        e, n = shape_at(x)
        nmat = np.zeros((n_t, n_w))
        for i in range(n_w):
            nmat[2 * e[i]:2 * e[i] + 4, i] = n[i]
        return nmat

    # Static equilibrium.
    kff = Kv[np.ix_(free, free)]
    zf = np.linalg.solve(kff, gv[free])
    z = np.zeros(n_v)
    z[free] = zf
    loads = gv[wheel_dof] - (Kv @ z)[wheel_dof]
    N0 = load_matrix(x0)
    u = spla.spsolve(K.tocsc(), N0 @ loads)
    delta = (loads / c_h) ** (2.0 / 3.0)
    z_wheel = N0.T @ u + profile(x0) + delta
    zf = np.linalg.solve(kff, gv[free] - Kv[np.ix_(free, wheel_dof)] @ z_wheel)
    z = np.zeros(n_v)
    z[free], z[wheel_dof] = zf, z_wheel
    k_h = 1.5 * c_h ** (2 / 3) * loads ** (1 / 3)
    alpha = 2 * contact_damping_ratio * np.sqrt(k_h * Mv[wheel_dof]) / loads

    a0, a1, a2 = 1 / (beta * dt**2), gamma / (beta * dt), 1 / (beta * dt)
    a3, a4, a5 = 1 / (2 * beta) - 1, gamma / beta - 1, 0.5 * dt * (gamma / beta - 2)
    lu = spla.splu((K + a0 * M + a1 * C).tocsc())
    kv_eff = Kv + a0 * np.diag(Mv) + a1 * Cv
    v = np.zeros(n_t)
    acc = np.zeros(n_t)
    zd = np.zeros(n_v)
    zdd = np.zeros(n_v)
    F = loads.copy()
    delta_prev = delta.copy()
    n_steps = int(round(duration / dt))
    out_f = [F.copy()]
    out_s = [kb * u[sleeper_dof] + cb * v[sleeper_dof]]
    B = np.zeros((n_v, n_w))
    B[wheel_dof, np.arange(n_w)] = 1.0
    f_ref = loads.max()
    for step in range(1, n_steps + 1):
        t = step * dt
        x = x0 + speed * t
        nmat = load_matrix(x)
        rhs = M @ (a0 * u + a2 * v + a3 * acc) + C @ (a1 * u + a4 * v + a5 * acc)
        sol = lu.solve(np.column_stack([rhs, nmat]))
        u_free, g_cols = sol[:, 0], sol[:, 1:]
        rhs_v = gv + Mv * (a0 * z + a2 * zd + a3 * zdd) + Cv @ (a1 * z + a4 * zd + a5 * zdd)
        vs = np.linalg.solve(kv_eff, np.column_stack([rhs_v, B]))
        z_free, v_cols = vs[:, 0], vs[:, 1:]
        A = nmat.T @ g_cols + B.T @ v_cols
        base = z_free[wheel_dof] - nmat.T @ u_free - profile(x)
        for _ in range(50):
            delta = base - A @ F
            pos = delta > 0
            dp = np.where(pos, delta, 0.0)
            damp = 1 + alpha * (delta - delta_prev) / dt
            on = pos & (damp > 0)
            s = c_h * dp**1.5
            f = np.where(on, s * damp, 0.0)
            df = np.where(on, 1.5 * c_h * np.sqrt(dp) * damp + s * alpha / dt, 0.0)
            res = F - f
            jac = np.eye(n_w) + df[:, None] * A
            step_f = -np.linalg.solve(jac, res)
            F = F + step_f
            if np.max(np.abs(step_f)) <= tol * f_ref and np.max(np.abs(res)) <= 10 * tol * f_ref:
                break
        else:
            raise RuntimeError(f"reference Newton did not converge at t = {t}")
        u_new = u_free + g_cols @ F
        z_new = z_free - v_cols @ F
        a_new = a0 * (u_new - u) - a2 * v - a3 * acc
        v = v + dt * ((1 - gamma) * acc + gamma * a_new)
        acc, u = a_new, u_new
        zdd_new = a0 * (z_new - z) - a2 * zd - a3 * zdd
        zd = zd + dt * ((1 - gamma) * zdd + gamma * zdd_new)
        zdd, z = zdd_new, z_new
        delta_prev = base - A @ F
        out_f.append(F.copy())
        out_s.append(kb * u[sleeper_dof] + cb * v[sleeper_dof])
    return {"contact_force": np.array(out_f).T, "sleeper_force": np.array(out_s).T,
            "static_wheel_loads": loads, "n_steps": n_steps}

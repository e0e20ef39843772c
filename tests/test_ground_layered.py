"""Tests of the analytical layered ground (issue 3).

References are independent of the implementation: closed-form Lamb kernels
and static Boussinesq / Cerruti solutions derived here, the Rayleigh-pole
residue of the closed-form kernel, a Haskell-Thomson transfer-matrix
(propagator) solution coded here, reciprocity, the 2.5D route as a second
integration method, and the published Rayleigh speed ratio.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import special
from scipy.integrate import simpson
from scipy.signal import find_peaks

from railvib.ground import (
    GroundModel, Layer, LayeredHalfspace, ground, preset_names, rayleigh_speed,
)
from railvib.ground import _stiffness as st

ETA = 0.1


def soft(thickness=None, eta=ETA):
    return Layer(thickness, cp=240.0, cs=120.0, rho=1800.0, loss_factor=eta)


def stiff(thickness=None, eta=ETA):
    return Layer(thickness, cp=700.0, cs=350.0, rho=2000.0, loss_factor=eta)


def complex_props(layer):
    cs = layer.cs * np.sqrt(1 + 1j * layer.loss_factor)
    cp = layer.cp * np.sqrt(1 + 1j * layer.loss_factor)
    mu = layer.rho * cs ** 2
    lam = layer.rho * cp ** 2 - 2 * mu
    return cp, cs, mu, lam


def lamb_kernels(layer, f, k):
    """Closed-form surface kernels of a homogeneous half-space (Lamb), z downward.

    u_z = -ks^2 nu_p / (mu R), u_L (per vertical load) = 1j k (B - 2 nu_p nu_s)/(mu R),
    u_L (per horizontal load) = -ks^2 nu_s / (mu R), u_T = 1 / (mu nu_s),
    R = B^2 - 4 k^2 nu_p nu_s, B = 2 k^2 - ks^2.
    """
    cp, cs, mu, _ = complex_props(layer)
    w = 2 * np.pi * f
    kp, ks = w / cp, w / cs
    nup = np.sqrt(k * k - kp * kp)
    nus = np.sqrt(k * k - ks * ks)
    b = 2 * k * k - ks * ks
    r = b * b - 4 * k * k * nup * nus
    return {"zz": -ks ** 2 * nup / (mu * r), "Lz": 1j * k * (b - 2 * nup * nus) / (mu * r),
            "LL": -ks ** 2 * nus / (mu * r), "TT": 1 / (mu * nus), "R": r, "kp": kp, "ks": ks,
            "mu": mu}


# --------------------------------------------------------------------------- Rayleigh speed


def test_rayleigh_speed_nu_one_third():
    # nu = 1/3  <=>  cp = 2 cs; published c_R / cs = 0.9325
    ratio = rayleigh_speed(240.0, 120.0) / 120.0
    assert abs(ratio / 0.9325 - 1) < 5e-4
    # the root satisfies the unsquared Rayleigh equation
    xi2 = ratio ** 2
    assert abs((2 - xi2) ** 2 - 4 * math.sqrt(1 - xi2 / 4) * math.sqrt(1 - xi2)) < 1e-12
    # and is the determinant root of the project's own stiffness matrix
    c = ground("soft").dispersion_curves([10.0, 100.0], 1)
    np.testing.assert_allclose(c[:, 0], ratio * 120.0, rtol=1e-9)


def test_rayleigh_speed_limits_and_arrays():
    c = rayleigh_speed(np.array([2.0, 1e6]), 1.0)
    # nu -> 0.5: c_R / cs -> 0.9553
    assert abs(c[1] - 0.9553) < 1e-3
    assert c[0] == pytest.approx(0.9325, rel=5e-4)


# --------------------------------------------------------------------------- kernels


def test_halfspace_kernels_equal_lamb_closed_form():
    lay = soft()
    model = LayeredHalfspace([lay])
    f = np.array([1.0, 30.0, 250.0])
    k = np.linspace(0.01, 40.0, 301)
    g = model.flexibility(f, k)
    for i, fr in enumerate(f):
        ref = lamb_kernels(lay, fr, k)
        for key in ("zz", "Lz", "LL", "TT"):
            np.testing.assert_allclose(g[key][i], ref[key], rtol=1e-9, atol=1e-9 * abs(ref["zz"]).max())
        # reciprocity of the P-SV kernel: G_zL = -G_Lz
        np.testing.assert_allclose(g["zL"][i], -g["Lz"][i], rtol=1e-8, atol=1e-25)


def test_layer_block_form_equals_plain_solve():
    cp = 240 * np.sqrt(1 + 0.1j)
    cs = 120 * np.sqrt(1 + 0.1j)
    for fr in (1.0, 100.0):
        k = np.concatenate([np.linspace(0.01, 30, 40), 5.0 + 1j * np.linspace(0, 20, 10)])
        om = np.full(k.shape, 2 * np.pi * fr)
        for h in (0.2, 3.0, 300.0):  # thick layer at high frequency: no overflow
            a = st.psv_layer_stiffness(k, om, cp, cs, 1800.0, h)
            b = st.psv_layer_stiffness_solve(k, om, cp, cs, 1800.0, h)
            assert np.all(np.isfinite(a))
            scale = np.abs(b).max(axis=(1, 2))[:, None, None]
            assert np.max(np.abs(a - b) / scale) < 1e-8


def _propagator_surface_flexibility(layers, f, k):
    """Haskell-Thomson transfer matrices (growing exponentials; moderate k h only)."""
    w = 2 * np.pi * f
    out = np.empty((k.size, 2, 2), dtype=complex)

    def wave_matrix(layer, kk, z):
        cp, cs, mu, _ = complex_props(layer)
        kp, ks = w / cp, w / cs
        nup, nus = np.sqrt(kk * kk - kp * kp), np.sqrt(kk * kk - ks * ks)
        b = 2 * kk * kk - ks * ks
        cols = []
        for s in (1, -1):  # potentials phi = exp(-s nu_p z), psi = exp(-s nu_s z)
            ep, es = np.exp(-s * nup * z), np.exp(-s * nus * z)
            # u_x = d phi/dx - d psi/dz, u_z = d phi/dz + d psi/dx, d/dx = -1j k
            cols.append(np.array([-1j * kk, -s * nup, 2j * mu * kk * s * nup, mu * b]) * ep)
            cols.append(np.array([s * nus, -1j * kk, -mu * b, 2j * mu * kk * s * nus]) * es)
        return np.array(cols).T  # rows u_x, u_z, s_zx, s_zz

    for j, kk in enumerate(k):
        prop = np.eye(4, dtype=complex)
        for lay in layers[:-1]:
            prop = wave_matrix(lay, kk, lay.thickness) @ np.linalg.inv(wave_matrix(lay, kk, 0.0)) @ prop
        down = wave_matrix(layers[-1], kk, 0.0)[:, [0, 1]]
        # s(bottom) = prop @ [u0; -p] = down @ a  ->  prop[:, :2] u0 - down a = prop[:, 2:] p
        mat = np.hstack([prop[:, :2], -down])
        for col in range(2):
            p = np.zeros(2)
            p[col] = 1.0
            sol = np.linalg.solve(mat, prop[:, 2:] @ p)
            out[j, :, col] = sol[:2]
    return out


def test_two_layer_kernels_equal_propagator_matrix_method():
    layers = [soft(3.0), Layer(2.0, 400.0, 200.0, 1900.0, 0.05), stiff()]
    model = LayeredHalfspace(layers)
    for fr in (5.0, 40.0):
        k = np.linspace(0.02, 3.0, 60)
        g = model.flexibility([fr], k)
        ref = _propagator_surface_flexibility(layers, fr, k)
        scale = np.abs(ref).max(axis=(1, 2))
        for (a, b), key in {(0, 0): "LL", (0, 1): "Lz", (1, 0): "zL", (1, 1): "zz"}.items():
            assert np.max(np.abs(g[key][0] - ref[:, a, b]) / scale) < 1e-8


def test_identical_layers_equal_halfspace():
    hs = LayeredHalfspace([soft()])
    lay = LayeredHalfspace([soft(1.3), soft(2.0), soft()])
    f = np.array([2.0, 20.0, 120.0])
    k = np.concatenate([np.linspace(0.0, 30.0, 200)])
    a, b = hs.flexibility(f, k), lay.flexibility(f, k)
    for key in ("zz", "Lz", "LL", "TT"):
        scale = np.abs(a["zz"]).max(axis=1, keepdims=True)
        assert np.max(np.abs(a[key] - b[key]) / scale) < 1e-8
    # complex tail-path wavenumbers too
    kc = 10.0 + 1j * np.linspace(-20, 20, 41)
    ga, _ = st.flexibility(kc, np.full(kc.size, 2 * np.pi * 50), [], (soft().complex_cp, soft().complex_cs, 1800.0))
    sub = [(1.3, soft().complex_cp, soft().complex_cs, 1800.0)]
    gb, _ = st.flexibility(kc, np.full(kc.size, 2 * np.pi * 50), sub, (soft().complex_cp, soft().complex_cs, 1800.0))
    assert np.max(np.abs(ga - gb)) / np.abs(ga).max() < 1e-8
    # receptances: the layered grid differs (extra layer range), so they agree to
    # the integration accuracy (< 1e-4 relative, i.e. 1e-3 dB)
    r = np.array([4.0, 10.0, 24.0])
    ua = hs.surface_receptance(f, r)
    ub = lay.surface_receptance(f, r)
    assert np.max(np.abs(ub / ua - 1)) < 1e-4


# --------------------------------------------------------------------------- statics


def test_low_frequency_matches_boussinesq_and_cerruti():
    lay = soft()
    model = LayeredHalfspace([lay])
    _, _, mu, lam = complex_props(lay)
    nu = lam / (2 * (lam + mu))
    r = np.array([1.0, 2.0, 5.0])
    exact = {
        "zz": (1 - nu) / (2 * np.pi * mu * r),               # Boussinesq
        "rz": -(1 - 2 * nu) / (4 * np.pi * mu * r),          # inward radial displacement
        "rr": 1 / (2 * np.pi * mu * r),                      # Cerruti, along the load
        "tt": (1 - nu) / (2 * np.pi * mu * r),               # Cerruti, across the load
    }
    errors = {}
    for f in (0.001, 0.01):
        for comp, ref in exact.items():
            u = model.surface_receptance([f], r, comp)[0]
            errors[comp, f] = np.abs(u / ref - 1)
    # k_s r <= 0.0026 at 0.01 Hz: within 0.5 %; the error is the O(k_s r) dynamic
    # correction, so it falls tenfold with the frequency
    for comp in exact:
        assert np.all(errors[comp, 0.01] < 5e-3)
    ratio = errors["zz", 0.01] / errors["zz", 0.001]
    assert np.all((ratio > 8) & (ratio < 12))


def test_disc_load_centre_displacement():
    lay = soft()
    model = LayeredHalfspace([lay])
    _, _, mu, lam = complex_props(lay)
    nu = lam / (2 * (lam + mu))
    a = 0.5
    u = model.surface_receptance([0.01], [0.0, 2.0], load_radius=a)[0]
    # uniform pressure on a disc: w(0) = F (1 - nu) / (pi mu a)
    assert abs(u[0] / ((1 - nu) / (np.pi * mu * a)) - 1) < 1e-3
    # far from the disc it acts as a point load
    up = model.surface_receptance([0.01], [2.0])[0]
    assert abs(u[1] / up[0] - 1) < 0.02


# --------------------------------------------------------------------------- far field


def test_far_field_is_the_rayleigh_pole_term():
    eta = 0.02
    lay = soft(eta=eta)
    model = LayeredHalfspace([lay])
    f = 100.0
    ref = lamb_kernels(lay, f, np.array([1.0]))
    kp, ks, mu = ref["kp"], ref["ks"], ref["mu"]
    xi = rayleigh_speed(lay.cp, lay.cs) / lay.cs
    k_r = ks / xi  # the complex Rayleigh pole (nu real: same eta on lambda and mu)

    def rayl(k):
        return (2 * k * k - ks * ks) ** 2 - 4 * k * k * np.sqrt(k * k - kp * kp) * np.sqrt(k * k - ks * ks)

    assert abs(rayl(k_r)) < 1e-10 * abs(k_r) ** 4
    h = 1e-6 * abs(k_r)
    residue = -ks ** 2 * np.sqrt(k_r ** 2 - kp ** 2) / (mu * (rayl(k_r + h) - rayl(k_r - h)) / (2 * h))
    r = np.arange(40.0, 60.0, 0.1)
    # u_z = 1/(2 pi) int G k J0 dk -> pole term -(i/2) k_R Res G H0^(2)(k_R r)
    u_pole = -0.5j * k_r * residue * special.hankel2(0, k_r * r)
    u = model.surface_receptance([f], r)[0]
    assert np.max(np.abs(np.abs(u / u_pole) - 1)) < 0.015
    assert np.max(np.abs(np.angle(u / u_pole))) < 0.015
    # phase speed and r^-1/2 decay (after removing the damping exp(Im k_R r))
    slope = np.polyfit(r, np.unwrap(np.angle(u)), 1)[0]
    assert abs(-slope / k_r.real - 1) < 1e-3
    assert abs(2 * np.pi * f / -slope / rayleigh_speed(lay.cp, lay.cs) - 1) < 2e-3
    decay = np.polyfit(np.log(r), np.log(np.abs(u) * np.exp(-k_r.imag * r)), 1)[0]
    assert abs(decay + 0.5) < 0.03


# --------------------------------------------------------------------------- dispersion


def test_two_layer_map_peaks_follow_determinant_modes():
    # the thesis ground (eta = 0.1): fundamental mode peak within 3 %
    model = ground("two_layer")
    f = np.array([5.0, 10.0, 20.0, 40.0, 100.0])
    c = model.dispersion_curves(f, 1)[:, 0]
    k = np.linspace(0.005, 8.0, 16000)
    m = np.abs(model.dispersion_map(f, k))
    for i, fr in enumerate(f):
        peaks, _ = find_peaks(m[i])
        assert np.min(np.abs(k[peaks] * c[i] / (2 * np.pi * fr) - 1)) < 0.03
    # lightly damped version of the same medium: every mode within 0.5 %
    light = LayeredHalfspace([soft(3.0, eta=0.01), stiff(eta=0.01)])
    f = np.array([20.0, 40.0, 100.0])
    c = light.dispersion_curves(f, 5)
    assert np.sum(np.isfinite(c)) >= 10
    m = np.abs(light.dispersion_map(f, k))
    for i, fr in enumerate(f):
        peaks, _ = find_peaks(m[i])
        for cj in c[i][np.isfinite(c[i])]:
            assert np.min(np.abs(k[peaks] * cj / (2 * np.pi * fr) - 1)) < 5e-3


def test_two_layer_fundamental_mode_limits():
    model = ground("two_layer")
    c = model.dispersion_curves([0.2, 5.0, 10.0, 20.0, 40.0, 100.0], 1)[:, 0]
    # reported in the issue note: 309.5, 282.1, 141.0, 112.8, 111.9 m/s at 5..100 Hz
    np.testing.assert_allclose(c[1:], [309.49, 282.06, 141.00, 112.82, 111.90], rtol=2e-4)
    assert np.all(np.diff(c) < 0)
    # long waves see the stiff half-space, short ones the soft layer
    assert abs(c[0] / rayleigh_speed(700.0, 350.0) - 1) < 2e-3
    assert abs(c[-1] / rayleigh_speed(240.0, 120.0) - 1) < 1e-4
    # Love modes exist between the two shear speeds
    love = model.dispersion_curves([20.0], 2, wave_type="love")[0]
    assert 120.0 < love[0] < 350.0


# --------------------------------------------------------------------------- convergence


def test_convergence_doubling_resolution_and_range():
    model = ground("two_layer")
    f = np.geomspace(1.0, 250.0, 97)
    r = np.array([4.0, 6.0, 8.0, 10.0, 24.0])
    u1 = model.surface_receptance(f, r)
    u2 = model.surface_receptance(f, r, k_resolution=2.0, k_range=2.0)
    change_db = np.abs(20 * np.log10(np.abs(u2 / u1)))
    assert change_db.max() < 0.1
    assert np.all(np.isfinite(u1)) and np.all(np.abs(u1) > 0)


# --------------------------------------------------------------------------- other components


def test_buried_reciprocity():
    model = ground("two_layer")
    f = [20.0]
    r = np.array([3.0, 8.0])
    d = 2.0
    a = model.surface_receptance(f, r, "rz", load_depth=d)
    b = model.surface_receptance(f, r, "zr", receiver_depth=d)
    np.testing.assert_allclose(a, -b, rtol=1e-6)
    a = model.surface_receptance(f, r, "zz", load_depth=d)
    b = model.surface_receptance(f, r, "zz", receiver_depth=d)
    np.testing.assert_allclose(a, b, rtol=1e-6)
    # surface reciprocity: zr = -rz
    np.testing.assert_allclose(model.surface_receptance(f, r, "zr"),
                               -model.surface_receptance(f, r, "rz"), rtol=1e-8)
    with pytest.raises(NotImplementedError):
        model.surface_receptance(f, r, load_depth=1.0, receiver_depth=1.0)


def test_transfer_receptance_cartesian_components():
    model = ground("two_layer")
    assert isinstance(model, GroundModel)
    f = [15.0, 60.0]
    x = np.array([5.0, 0.0, 3.0])
    y = np.array([0.0, 5.0, 4.0])
    r = np.hypot(x, y)
    phi = np.arctan2(y, x)
    u = {c: model.surface_receptance(f, [5.0], c)[:, 0] for c in ("zz", "rz", "zr", "rr", "tt")}
    t = {c: model.transfer_receptance(f, x, y, c) for c in ("zz", "xz", "yz", "zx", "xx", "yy", "xy", "yx")}
    assert np.allclose(r, 5.0)
    np.testing.assert_allclose(t["zz"], np.repeat(u["zz"][:, None], 3, axis=1), rtol=1e-12)
    np.testing.assert_allclose(t["xz"], u["rz"][:, None] * np.cos(phi), rtol=1e-12, atol=1e-25)
    np.testing.assert_allclose(t["yz"], u["rz"][:, None] * np.sin(phi), rtol=1e-12, atol=1e-25)
    np.testing.assert_allclose(t["xx"][:, 0], u["rr"], rtol=1e-12)
    np.testing.assert_allclose(t["xx"][:, 1], u["tt"], rtol=1e-12)
    np.testing.assert_allclose(t["yy"][:, 0], u["tt"], rtol=1e-12)
    np.testing.assert_allclose(t["xy"], t["yx"], rtol=1e-12)
    np.testing.assert_allclose(t["zx"], -t["xz"], rtol=1e-8)


def test_25d_form_inverts_to_the_point_response():
    model = ground("two_layer")
    f = [20.0]
    x, y = 3.0, 5.0
    kx = np.linspace(0.0, 14.0, 1401)
    for comp, parity in (("zz", "even"), ("yz", "even"), ("xz", "odd"), ("xy", "odd")):
        big_u = model.receptance_25d(f, kx, [y], comp)[0, :, 0]
        if parity == "even":
            u = simpson(big_u * np.cos(kx * x), x=kx) / np.pi
        else:
            u = -1j * simpson(big_u * np.sin(kx * x), x=kx) / np.pi
        ref = model.transfer_receptance(f, [x], [y], comp)[0, 0]
        assert abs(u / ref - 1) < 2e-3, comp


# --------------------------------------------------------------------------- presets


def test_presets():
    assert set(preset_names()) == {"soft", "stiff", "two_layer", "horstwalde", "london_clay"}
    two = ground("two_layer")
    assert two.layers[0].thickness == 3.0 and two.layers[0].cs == 120.0
    assert two.layers[1].cp == 700.0 and two.layers[1].loss_factor == 0.1
    # table 4.1: E = 69.12 MPa and 653.3 MPa, nu = 0.333
    assert two.layers[0].youngs_modulus == pytest.approx(69.12e6, rel=1e-3)
    assert two.layers[1].youngs_modulus == pytest.approx(653.3e6, rel=1e-3)
    hw = ground("horstwalde").layers[0]
    assert hw.poisson_ratio == pytest.approx(0.485, abs=1e-3)
    assert hw.youngs_modulus == pytest.approx(361.1e6, rel=2e-3)
    lc = ground("london_clay", upper_layer_thickness=5.0)
    assert [lay.loss_factor for lay in lc.layers] == pytest.approx([0.084, 0.078])
    lay = Layer.from_moduli(1.0, 69.12e6, 1 / 3, 1800.0, 0.1)
    assert lay.cp == pytest.approx(240.0, rel=1e-3) and lay.cs == pytest.approx(120.0, rel=1e-3)


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize("make, name", [
    (lambda: Layer(1.0, 240.0, 230.0, 1800.0, 0.1), "cs"),
    (lambda: Layer(-1.0, 240.0, 120.0, 1800.0, 0.1), "thickness"),
    (lambda: Layer(1.0, 240.0, 120.0, 0.0, 0.1), "rho"),
    (lambda: Layer(1.0, float("nan"), 120.0, 1800.0, 0.1), "cp"),
    (lambda: Layer(1.0, 240.0, 120.0, 1800.0, -0.1), "loss_factor"),
    (lambda: Layer.from_moduli(1.0, 1e8, 0.5, 1800.0, 0.1), "poisson_ratio"),
    (lambda: Layer.from_moduli(1.0, -1e8, 0.3, 1800.0, 0.1), "youngs_modulus"),
    (lambda: LayeredHalfspace([soft(3.0)]), "layers[0].thickness"),
    (lambda: LayeredHalfspace([soft(), stiff()]), "layers[0].thickness"),
    (lambda: LayeredHalfspace([]), "layers"),
    (lambda: LayeredHalfspace([1.0]), "layers[0]"),
    (lambda: ground("soft").surface_receptance([10.0], [0.0, 1.0]), "r"),
    (lambda: ground("soft").surface_receptance([10.0], [-1.0]), "r"),
    (lambda: ground("soft").surface_receptance([-10.0], [1.0]), "f"),
    (lambda: ground("soft").surface_receptance([10.0], [1.0], "qq"), "component"),
    (lambda: ground("soft").surface_receptance([10.0], [1.0], load_radius=-1), "load_radius"),
    (lambda: ground("soft").transfer_receptance([10.0], [0.0], [0.0]), "x, y"),
    (lambda: ground("soft").receptance_25d([10.0], [1.0], [0.0]), "y"),
    (lambda: LayeredHalfspace([soft(eta=0.0)]).surface_receptance([10.0], [1.0]),
     "layers[0].loss_factor"),
    (lambda: ground("nope"), "name"),
    (lambda: ground("london_clay"), "upper_layer_thickness"),
    (lambda: ground("soft").dispersion_curves([10.0], 0), "n_modes"),
    (lambda: rayleigh_speed(100.0, 120.0), "cs"),
])
def test_bad_input_names_the_parameter(make, name):
    with pytest.raises(ValueError, match=r"^" + __import__("re").escape(name) + " = "):
        make()


# --------------------------------------------------------------------------- plots


def test_plots_return_figures():
    from matplotlib.figure import Figure

    from railvib.ground.plots import plot_dispersion_map, plot_receptance

    model = ground("two_layer")
    f = np.geomspace(1, 250, 20)
    d = np.array([4.0, 12.0, 24.0])
    fig = plot_receptance(f, model.surface_receptance(f, d), d, title="two-layer")
    assert isinstance(fig, Figure) and len(fig.axes[0].lines) == 3
    k = np.linspace(0.01, 10, 100)
    fig = plot_dispersion_map(f, k, model.dispersion_map(f, k), curves=model.dispersion_curves(f, 2))
    assert isinstance(fig, Figure)
    with pytest.raises(ValueError, match="^receptance = "):
        plot_receptance(f, np.ones((3, 3)), d)


def test_25d_convergence():
    model = ground("two_layer")
    f = [5.0, 50.0, 200.0]
    kx = np.linspace(0.0, 15.0, 16)
    y = np.array([1.0, 5.0, 20.0])
    for comp in ("zz", "xy"):
        a = model.receptance_25d(f, kx, y, comp)
        b = model.receptance_25d(f, kx, y, comp, k_resolution=2.0, k_range=2.0)
        # relative to the largest value over k_x (what an inverse FFT over k_x sees)
        assert np.max(np.abs(b - a) / np.abs(a).max(axis=1, keepdims=True)) < 1e-3


def test_large_argument_hankel_expansion_matches_scipy():
    # The tail paths use Hankel's asymptotic expansion for |z| > 35: it must
    # agree with scipy's AMOS values in the decaying half-planes used there.
    from scipy import special

    from railvib.ground.layered import _hankel_fn

    rng = np.random.default_rng(1)
    mag = rng.uniform(20.0, 3000.0, 4000)
    for kind, fn, lo, hi in ((1, special.hankel1, 0.0, 1.5), (2, special.hankel2, -1.5, 0.0)):
        z = mag * np.exp(1j * rng.uniform(lo, hi, mag.size))
        for order in (0, 1, 2):
            ref = fn(order, z)
            ok = np.isfinite(ref) & (np.abs(ref) > 1e-300)
            np.testing.assert_allclose(_hankel_fn(kind, order, z[ok]), ref[ok], rtol=1e-12)


def _direct_and_fast(model, f, r, comps, load_radius=0.0, receiver_depth=0.0):
    eta = model._check_damping()
    args = (np.asarray(f, dtype=float), np.asarray(r, dtype=float), comps, 0.0, receiver_depth,
            load_radius, 1.0, 1.0, eta)
    return model._hankel_direct(*args), model._hankel(*args)


def test_shared_grid_matrix_product_equals_the_direct_transform_for_one_frequency():
    # A frequency alone gets the same grid as the direct form: only the
    # arithmetic (one matrix product, H^(2) as the conjugate of H^(1)) differs.
    model = ground("two_layer")
    r = np.array([0.7, 4.0, 6.3, 10.0, 24.0, 61.0])
    comps = ("zz", "rz", "zr", "rr", "tt")
    for f in ([3.0], [140.0]):
        direct, fast = _direct_and_fast(model, f, r, comps)
        for comp in comps:
            scale = np.abs(direct[comp]).max()
            np.testing.assert_allclose(fast[comp], direct[comp], rtol=1e-9, atol=1e-12 * scale)


def test_shared_grid_of_a_frequency_block_matches_the_direct_transform():
    # Blocks of ground frequencies (as hybrid.ground_mobilities evaluates them:
    # 8 frequencies 0.25 Hz apart, and a spread set) on one shared grid, against
    # one grid per frequency: differences are the quadrature error (< 1e-5 of
    # the largest response at a frequency, i.e. < 1e-4 dB), for point and disc
    # loads and a buried receiver.
    r = np.hypot(np.arange(-20.0, 21.0, 1.016) + 0.3, 4.0)
    blocks = (2.0 + 0.25 * np.arange(8), 140.0 + 0.25 * np.arange(8), np.geomspace(5.0, 40.0, 6))
    for name in ("soft", "two_layer"):
        model = ground(name)
        for f in blocks:
            for comps, a, depth in ((("zz", "rr", "tt"), 0.0, 0.0), (("zz",), 0.3, 0.0),
                                    (("rz",), 0.0, 1.5)):
                direct, fast = _direct_and_fast(model, f, r, comps, a, depth)
                for comp in comps:
                    scale = np.abs(direct[comp]).max(axis=1, keepdims=True)
                    err = np.abs(fast[comp] - direct[comp]) / scale
                    assert err.max() < 1e-5, (name, f[0], comp, a, depth, err.max())


# ------------------------------------------------------- product integration


def _count_stiffness_points(monkeypatch):
    from railvib.ground import _stiffness as st

    counted = {"points": 0}
    original = st.flexibility

    def counting(k, omega, *args, **kwargs):
        counted["points"] += np.size(k)
        return original(k, omega, *args, **kwargs)

    monkeypatch.setattr(st, "flexibility", counting)
    return counted


def test_integrand_is_evaluated_on_its_own_panels_not_the_bessel_panels(monkeypatch):
    # soft_regular-like distances (4-81 m): at 250 Hz the Bessel oscillation at
    # 81 m sets about 3200 quadrature nodes per frequency, but the integrand is
    # smooth on the scale of the damping-broadened poles (eta k): it is evaluated
    # at fewer than 1000 wavenumbers per frequency (576 measured; 3232 before).
    counted = _count_stiffness_points(monkeypatch)
    r = np.hypot(np.arange(-80.0, 81.0, 1.016) + 0.3, 4.0)[::10]
    f = 250.0 + 0.25 * np.arange(64)
    u = ground("soft").surface_receptance(f, r)
    assert np.all(np.isfinite(u))
    assert counted["points"] / f.size < 1000, counted["points"] / f.size


def test_product_integration_matches_the_direct_transform_where_panels_merge(monkeypatch):
    # 64 ground frequencies on one grid (as hybrid evaluates them) and distances
    # 4-81 m, where integrand panels merge many Bessel panels (checked by the
    # count of stiffness evaluations): against the direct form (one grid per
    # frequency, the integrand at every quadrature node).  Measured < 4e-7 of
    # the largest response at a frequency (< 4e-6 dB); tolerance 2e-6 (2e-5 dB).
    r = np.hypot(np.arange(-80.0, 81.0, 1.016) + 0.3, 4.0)[::7]
    sel = np.array([0, 37, 63])
    cases = (("soft", 250.0, ("zz", "rr", "tt"), 0.0, 0.0), ("soft", 140.0, ("zz",), 0.3, 0.0),
             ("soft", 140.0, ("rz",), 0.0, 1.5), ("stiff", 250.0, ("zz",), 0.0, 0.0),
             ("two_layer", 250.0, ("zz",), 0.0, 0.0))
    counted = _count_stiffness_points(monkeypatch)
    for name, f0, comps, a, depth in cases:
        model = ground(name)
        f = f0 + 0.25 * np.arange(64)
        args = (r, comps, 0.0, depth, a, 1.0, 1.0, model._check_damping())
        counted["points"] = 0
        fast = model._hankel(f, *args)
        fast_per_f = counted["points"] / f.size
        counted["points"] = 0
        direct = model._hankel_direct(f[sel], *args)
        direct_per_f = counted["points"] / sel.size
        assert fast_per_f < 0.6 * direct_per_f, (name, f0, fast_per_f, direct_per_f)
        for comp in comps:
            scale = np.abs(direct[comp]).max(axis=1, keepdims=True)
            err = np.abs(fast[comp][sel] - direct[comp]) / scale
            assert err.max() < 2e-6, (name, f0, comp, a, depth, err.max())


def test_a_buried_point_load_on_its_axis_is_refused_naming_r():
    # r = 0 under a buried point load was a ZeroDivisionError in the wavenumber grid
    from railvib.ground import Layer, LayeredHalfspace

    g = LayeredHalfspace([Layer(None, 300.0, 150.0, 1800.0, 0.05)])
    with pytest.raises(ValueError, match=r"^r = .*r = 0 needs load_radius > 0.*1e-3 m"):
        g.surface_receptance([10.0], [0.0, 5.0], load_depth=2.0)
    near = g.surface_receptance([10.0], [1e-3], load_depth=2.0)
    disc = g.surface_receptance([10.0], [0.0], load_depth=2.0, load_radius=0.05)
    assert np.all(np.isfinite(near)) and abs(20 * np.log10(abs(near[0, 0] / disc[0, 0]))) < 0.1

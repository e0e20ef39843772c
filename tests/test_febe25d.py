"""Tests of the 2.5D finite-element section (railvib.ground.febe25d).

References are independent closed forms: thin-plate theory for the simply
supported plate strip of thesis app. B-C (cut-on frequencies, eq. B.8; point
mobility, eqs. B.10 / C.16, re-derived in the docstring of
``test_plate_strip_point_mobility_matches_thin_plate_theory``), bar and
Euler-Bernoulli beam theory for a slender solid section.  The element-level
checks (symmetry, rigid-body modes, uniform strain, mass, K1 sign) are Rust
tests: ``cargo test --release fe25d``.
"""

from __future__ import annotations

import numpy as np
import pytest

from railvib.ground import febe25d as fb

STEEL = fb.SolidMaterial(young=2.1e11, poisson=0.3, density=7850.0)
AL_UNDAMPED = fb.SolidMaterial(young=7.1e10, poisson=0.332, density=2700.0, loss_factor=0.0)


def db(a, b):
    return 20 * np.log10(np.abs(a) / np.abs(b))


# --------------------------------------------------------------------------
# plate strip (thesis app. B, C)
# --------------------------------------------------------------------------


def test_plate_strip_cut_on_frequencies_match_eq_b8_within_2_percent():
    strip = fb.plate_strip(width=1.0, thickness=6e-3, material=AL_UNDAMPED, n_elements=40)
    fe = fb.dispersion_frequencies(strip, [0.0])[0]
    exact = fb.plate_strip_cut_on_frequencies(1.0, 6e-3, AL_UNDAMPED, 8)   # 14.8 m^2 Hz, up to 950 Hz
    assert exact[0] == pytest.approx(14.8, rel=0.01)
    err = fe[:8] / exact - 1
    assert np.all(np.abs(err) < 0.02), err
    # triangles on the same strip give the same cut-ons
    tri = fb.plate_strip(width=1.0, thickness=6e-3, material=AL_UNDAMPED, n_elements=40, element="tri6")
    ft = fb.dispersion_frequencies(tri, [0.0])[0]
    assert np.all(np.abs(ft[:8] / exact - 1) < 0.02), ft[:8] / exact - 1


def test_plate_strip_dispersion_curves_follow_thin_plate_theory():
    # above cut-on, mode m propagates with k_x1 = sqrt(k_B^2 - (m pi / L)^2) (eq. B.6)
    strip = fb.plate_strip(material=AL_UNDAMPED, n_elements=16)
    f = 200.0
    ks = fb.dispersion_wavenumbers(strip, [f])[0]
    d = AL_UNDAMPED.young * 6e-3**3 / (12 * (1 - AL_UNDAMPED.poisson**2))
    kb = (AL_UNDAMPED.density * 6e-3 * (2 * np.pi * f) ** 2 / d) ** 0.25
    propagating = np.sort(ks[(np.abs(ks.imag) < 1e-4 * np.abs(ks)) & (ks.real > 0)].real)
    m = np.arange(1, int(kb / np.pi) + 1)
    expected = np.sqrt(kb**2 - (m * np.pi) ** 2)
    for k in expected:
        assert np.min(np.abs(propagating - k)) < 0.02 * k, (k, propagating)
    # frequencies at a real wavenumber (eq. B.13) against (k^2 + a^2)^2 = k_B^4
    k = 5.0
    fr = fb.dispersion_frequencies(strip, [k])[0]
    # (16 elements across: the fourth mode, 8 elements per wavelength, is 2 % high)
    m = np.arange(1, 4)
    exact = (k**2 + (m * np.pi) ** 2) * np.sqrt(d / (AL_UNDAMPED.density * 6e-3)) / (2 * np.pi)
    assert np.all(np.abs(fr[:3] / exact - 1) < 0.01), fr[:3] / exact


def _mobility_grid(f, kb, eta):
    """k >= 0 resolving the propagating poles (|Im k| ~ eta k_B / 4) and the near field."""
    fine = np.linspace(0.0, 1.6 * kb, int(1.6 / (eta / 40)) + 1)
    tail = np.geomspace(1.6 * kb, max(300.0, 50 * kb), 160)[1:]
    return np.concatenate([fine, tail])


@pytest.mark.slow
def test_plate_strip_point_mobility_matches_thin_plate_theory():
    """2.5D solid FE (forced response, inverse transform at x = 0) vs thesis eq. B.10.

    Derivation (thin plate, simply supported at y = 0, L; checked against the
    thesis): the modal load of F delta(x) delta(y - y0) is
    ``F_m = (2 F / L) sin(a y0) delta(x)``, a = m pi / L, and the modal
    equation transforms to ``D ((k^2 + a^2)^2 - k_B^4) W_m = F_m``; with
    ``k1^2 = k_B^2 - a^2``, ``k2^2 = -k_B^2 - a^2`` (Im k <= 0) the residues give
    ``w_m(x) = -i F_m / (2 D k1 (k1^2 - k2^2)) [exp(-i k1|x|) - k1/k2 exp(-i k2|x|)]``,
    eq. C.13, and the point mobility ``i omega w / F`` at x = 0 is eq. B.10.
    The thesis formulas agree with this derivation.
    """
    mat = fb.ALUMINIUM        # eta = 0.1, thesis table B.1
    strip = fb.plate_strip(material=mat, n_elements=40)
    y0 = 0.37
    node = strip.nearest_node(y0, 0.0)
    assert strip.nodes[node][1] == 0.0       # a mid-thickness node
    y0 = strip.nodes[node][0]
    d = mat.young * 6e-3**3 / (12 * (1 - mat.poisson**2))
    # between the cut-ons (14.8 m^2 Hz) and below the first one
    f_cut = fb.plate_strip_cut_on_frequencies(1.0, 6e-3, mat, 7)
    f = np.concatenate([[6.0], np.sqrt(f_cut[:-1] * f_cut[1:])])
    fe = []
    for fi in f:
        kb = (mat.density * 6e-3 * (2 * np.pi * fi) ** 2 / d) ** 0.25
        k = _mobility_grid(fi, max(kb, np.pi), mat.loss_factor)
        u = fb.receptance(strip, [fi], (node, "z"), (node, "z"), x=0.0, wavenumbers=k)[0, 0]
        fe.append(2j * np.pi * fi * u)
    fe = np.array(fe)
    exact = fb.plate_strip_mobility(f, 1.0, 6e-3, mat, y0)
    err = db(fe, exact)
    assert np.all(np.abs(err) < 1.0), dict(zip(f.round(1), err.round(3)))


# --------------------------------------------------------------------------
# a slender solid section against bar and beam theory
# --------------------------------------------------------------------------


def _rectangle(b, h, nx, nz):
    ys = np.linspace(0, b, 2 * nx + 1)
    zs = np.linspace(0, h, 2 * nz + 1)
    grid = np.array([[y, z] for z in zs for y in ys])
    n = 2 * nx + 1
    els = []
    for j in range(nz):
        for i in range(nx):
            g = lambda a, c: (2 * j + c) * n + 2 * i + a  # noqa: E731
            els.append(fb.Element((g(0, 0), g(2, 0), g(2, 2), g(0, 2), g(1, 0), g(2, 1), g(1, 2), g(0, 1))))
    used = sorted({x for e in els for x in e.nodes})
    ren = {o: k for k, o in enumerate(used)}
    return grid[used], [fb.Element(tuple(ren[x] for x in e.nodes)) for e in els]


def test_slender_bar_longitudinal_and_bending_waves():
    b, h = 0.1, 0.05
    nodes, els = _rectangle(b, h, 4, 2)
    sec = fb.Section(nodes=nodes, elements=els, materials=(STEEL,))
    # bending wavenumber at 50 Hz, Euler-Bernoulli: k^4 = rho A omega^2 / (E I)
    f = 50.0
    w = 2 * np.pi * f
    kz = (STEEL.density * 12 * w**2 / (STEEL.young * h**2)) ** 0.25
    ky = (STEEL.density * 12 * w**2 / (STEEL.young * b**2)) ** 0.25
    kl = w / np.sqrt(STEEL.young / STEEL.density)
    ks = fb.dispersion_wavenumbers(sec, [f])[0]
    prop = ks[(np.abs(ks.imag) < 1e-4 * np.abs(ks)) & (ks.real > 0)].real
    for target, name in ((kz, "vertical bending"), (ky, "lateral bending"), (kl, "longitudinal")):
        assert np.min(np.abs(prop / target - 1)) < 0.01, (name, target, prop)


def test_beam_on_springs_receptance_along_track_matches_closed_form():
    # a beam (EI, m) on a continuous spring bed s (Winkler) at one node: the
    # inverse transform of 1 / (EI k^4 + s - m omega^2) against the closed form
    ei, m, s, eta = 6.4e6, 60.0, 4e7, 0.05
    sec = fb.Section(nodes=np.array([[0.0, 0.0]]), elements=(), materials=(),
                     beams=(fb.Beam(node=0, bending_stiffness_z=ei, mass_per_length=m, loss_factor=eta),),
                     springs=(fb.Spring(node_a=0, node_b=None, stiffness=(1e7, 1e7, s)),))
    f = 80.0
    w = 2 * np.pi * f
    lam4 = (s - m * w**2) / (4 * ei * (1 + 1j * eta))
    lam = lam4**0.25
    lam = lam if lam.real > 0 else -lam
    k = np.linspace(0, 60, 20001)
    x = np.array([0.0, 1.5])
    u = fb.receptance(sec, [f], (0, "z"), (0, "z"), x=x, wavenumbers=k)[0]
    # w(x) = 1/(8 EI lam^3) exp(-lam x)(cos lam x + sin lam x), complex lam (Re > 0)
    exact = np.exp(-lam * x) * (np.cos(lam * x) + np.sin(lam * x)) / (8 * ei * (1 + 1j * eta) * lam**3)
    assert np.all(np.abs(db(u, exact)) < 0.05), db(u, exact)


# --------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------


def _strip_parts():
    s = fb.plate_strip(material=STEEL, n_elements=3)
    return s.nodes.copy(), list(s.elements), s.fixed


def test_inverted_element_is_rejected_naming_it():
    nodes, els, fixed = _strip_parts()
    e = els[1].nodes
    els[1] = fb.Element((e[0], e[3], e[2], e[1], e[7], e[6], e[5], e[4]))
    sec = fb.Section(nodes=nodes, elements=els, materials=(STEEL,), fixed=fixed)
    with pytest.raises(ValueError, match=r"elements\[1\].*inverted"):
        sec.n_dof


def test_degenerate_element_is_rejected_naming_it():
    nodes, els, fixed = _strip_parts()
    e = els[2].nodes
    nodes[e[2]] = nodes[e[1]]         # collapse an edge
    sec = fb.Section(nodes=nodes, elements=els, materials=(STEEL,), fixed=fixed)
    with pytest.raises(ValueError, match=r"elements\[2\].*(degenerate|distorted)"):
        sec.n_dof
    nodes, els, fixed = _strip_parts()
    e = els[0].nodes
    els[0] = fb.Element((e[0], e[1], e[2], e[0], e[4], e[5], e[6], e[7]))
    with pytest.raises(ValueError, match=r"elements\[0\].*appears twice"):
        fb.Section(nodes=nodes, elements=els, materials=(STEEL,), fixed=fixed)


def test_out_of_range_node_index_names_the_element_or_item():
    nodes, els, fixed = _strip_parts()
    els[1] = fb.Element(els[1].nodes[:7] + (999,))
    with pytest.raises(ValueError, match=r"elements\[1\].*999"):
        fb.Section(nodes=nodes, elements=els, materials=(STEEL,))
    nodes, els, fixed = _strip_parts()
    with pytest.raises(ValueError, match=r"beams\[0\]\.node.*77"):
        fb.Section(nodes=nodes, elements=els, materials=(STEEL,),
                   beams=(fb.Beam(node=77, bending_stiffness_z=1.0, mass_per_length=1.0),))
    with pytest.raises(ValueError, match=r"fixed\[0\]"):
        fb.Section(nodes=nodes, elements=els, materials=(STEEL,), fixed=((-1, "z"),))
    sec = fb.Section(nodes=nodes, elements=els, materials=(STEEL,), fixed=fixed)
    with pytest.raises(ValueError, match=r"loads\[0\].*5000"):
        fb.forced_response(sec, [10.0], [1.0], [(5000, "z")], [(0, "z")])
    with pytest.raises(ValueError, match=r"outputs\[0\]"):
        fb.forced_response(sec, [10.0], [1.0], [(0, "z")], [(0, "w")])
    with pytest.raises(ValueError, match=r"nodes\[.*not connected"):
        fb.Section(nodes=np.vstack([nodes, [[5.0, 5.0]]]), elements=els, materials=(STEEL,))


def test_negative_material_values_are_rejected():
    with pytest.raises(ValueError, match="young"):
        fb.SolidMaterial(young=-1.0, poisson=0.3, density=1000.0)
    with pytest.raises(ValueError, match="density"):
        fb.SolidMaterial(young=1e9, poisson=0.3, density=-5.0)
    with pytest.raises(ValueError, match="poisson"):
        fb.SolidMaterial(young=1e9, poisson=0.5, density=1000.0)
    with pytest.raises(ValueError, match="loss_factor"):
        fb.SolidMaterial(young=1e9, poisson=0.3, density=1000.0, loss_factor=-0.1)
    with pytest.raises(ValueError, match="mass_per_length"):
        fb.Beam(node=0, bending_stiffness_z=1.0, mass_per_length=-1.0)
    with pytest.raises(ValueError, match=r"stiffness\[2\]"):
        fb.Spring(node_a=0, node_b=None, stiffness=(1.0, 1.0, -1.0))


def test_free_section_at_rest_is_a_singular_matrix_error_not_nan():
    from railvib import SingularMatrixError
    nodes, els, _ = _strip_parts()
    sec = fb.Section(nodes=nodes, elements=els, materials=(STEEL,))    # no supports
    with pytest.raises(SingularMatrixError):
        fb.forced_response(sec, [0.0], [0.0], [(0, "z")], [(0, "z")])


def test_fe_be_model_names_a_bad_section():
    # the FE-BE model itself is tested in tests/test_febe_coupling.py and test_febe_tunnel.py
    with pytest.raises(ValueError, match="section"):
        fb.Model(section=None, mesh=None, materials=(), load_node=0)

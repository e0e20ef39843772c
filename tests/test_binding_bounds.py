"""Out-of-range indices and counts at every binding of railvib._core and its
Python wrappers: each is a ValueError naming the argument (never pyo3's
PanicException, a BaseException that ``except Exception`` misses, nor an
OverflowError from a negative number)."""

from __future__ import annotations

import numpy as np
import pytest

from railvib import _core, presets, timedomain as td, vehicle as V
from railvib.ground import Layer
from railvib.ground import bem25d as b

SOIL = Layer(None, 400.0, 200.0, 2000.0, 0.05)


def _surface():
    """A symmetric flat surface mesh: 9 nodes, 4 elements, open ends at nodes 0 and 8."""
    nodes, el = b.flat_surface_mesh(1.0, 4.0)
    return nodes, el, (np.arange(el.shape[0]), np.zeros(el.shape[0], bool))


def _raises_value_error(call, *words):
    """``call()`` raises ValueError (not a BaseException-only or other error) whose message has ``words``."""
    try:
        call()
    except ValueError as exc:
        msg = str(exc)
        for w in words:
            assert w in msg, (w, msg)
        return msg
    except BaseException as exc:  # noqa: BLE001 - the point of the test
        pytest.fail(f"{type(exc).__name__} instead of ValueError: {exc}")
    pytest.fail("no error raised")


# --------------------------------------------------------------- BE mesh (Python)


@pytest.mark.parametrize("entry, words", [
    ((0, 14), ("truncated_ends[2]", "(0, 14)", "node", "14", "[0, 8]")),      # too large (was a panic)
    ((0, -1), ("truncated_ends[2]", "(0, -1)", "node", "-1", "[0, 8]")),      # negative
    ((1, 8), ("truncated_ends[2]", "(1, 8)", "domain", "[0, 0]")),            # missing domain (was ignored)
    ((-1, 8), ("truncated_ends[2]", "(-1, 8)", "domain", "[0, 0]")),
    ((0, 4), ("truncated_ends[2]", "(0, 4)", "not an open end", "[0, 8]")),   # an inner node (was ignored)
    ((0, 1.5), ("truncated_ends[2]", "node", "integer")),
])
def test_mesh_truncated_ends_out_of_range_name_the_entry(entry, words):
    nodes, el, dom = _surface()
    _raises_value_error(lambda: b.Mesh(nodes, el, (dom,), ((0, 0), (0, 8), entry)), *words)


def test_mesh_missing_truncation_blames_the_open_end():
    nodes, el, dom = _surface()
    _raises_value_error(lambda: b.Model(b.Mesh(nodes, el, (dom,), ((0, 0),)), (SOIL,),
                                        b.BoundaryConditions.free(9), load_node=4).response_fk([10.0], [0.1], [0.0]),
                        "open end at node 8")


@pytest.mark.parametrize("kw, words", [
    ({"load_node": 9}, ("load_node", "[0, 8]")),
    ({"load_node": -1}, ("load_node", "[0, 8]")),
    ({"load_elements": (4,)}, ("load_elements", "[0, 3]")),
    ({"load_elements": (-1,)}, ("load_elements", "[0, 3]")),
])
def test_model_load_indices_out_of_range(kw, words):
    nodes, el, dom = _surface()
    mesh = b.Mesh(nodes, el, (dom,), ((0, 0), (0, 8)))
    _raises_value_error(lambda: b.Model(mesh, (SOIL,), b.BoundaryConditions.free(9), **kw), *words)


# ------------------------------------------------------ BE solver (Rust binding)


MESH_KEYS = ("nodes", "elements", "domains", "bc_ca", "bc_cb", "truncated_ends")


def _solve_args():
    nodes, el, (idx, fl) = _surface()
    dom = (SOIL.cp, SOIL.cs, SOIL.rho, SOIL.loss_factor, [int(i) for i in idx], [bool(f) for f in fl])
    return dict(nodes=np.ascontiguousarray(nodes), elements=np.ascontiguousarray(el.astype(np.int64)),
                domains=[dom], bc_ca=np.zeros((9, 3), complex), bc_cb=np.ones((9, 3), complex),
                truncated_ends=[(0, 0), (0, 8)], loads=[(4, 2)], outputs=[(1, 0.0)],
                frequencies=np.array([10.0]), wavenumbers=[[0.1]], edge_wavenumbers=None)


def _solve(**change):
    args = _solve_args()
    args.update(change)
    mesh = {key: args.pop(key) for key in MESH_KEYS}
    return _core.bem25d_solve(mesh, **args)


def test_bem25d_solve_accepts_the_valid_arguments():
    raw, info = _solve()
    assert raw[0].size == 3 and np.all(np.isfinite(raw[0])) and info["symmetric"]


@pytest.mark.parametrize("change, words", [
    # truncated_ends: too large on a symmetric mesh (was a PanicException), negative
    # (was an OverflowError), a missing domain (was ignored), not an open end (was ignored)
    ({"truncated_ends": [(0, 0), (0, 8), (0, 14)]}, ("truncated_ends[2]", "node", "14", "[0, 8]")),
    ({"truncated_ends": [(0, 0), (0, 8), (0, -1)]}, ("truncated_ends[2]", "node", "-1", "[0, 8]")),
    ({"truncated_ends": [(0, 0), (0, 8), (1, 8)]}, ("truncated_ends[2]", "domain", "[0, 0]")),
    ({"truncated_ends": [(0, 0), (0, 8), (-1, 8)]}, ("truncated_ends[2]", "domain", "[0, 0]")),
    ({"truncated_ends": [(0, 0), (0, 8), (0, 4)]}, ("truncated_ends[2]", "not an open end", "[0, 8]")),
    ({"loads": [(9, 2)]}, ("loads[0]", "node", "[0, 8]")),
    ({"loads": [(-2, 2)]}, ("loads[0]", "node", "-2")),
    ({"loads": [(4, 3)]}, ("loads[0]", "component", "[0, 2]")),
    ({"loads": [(4, -1)]}, ("loads[0]", "component", "-1")),
    ({"outputs": [(4, 0.0)]}, ("outputs[0]", "element", "[0, 3]")),
    ({"outputs": [(-1, 0.0)]}, ("outputs[0]", "element", "-1")),
    ({"outputs": [(1, 1.5)]}, ("outputs[0]", "xi")),
])
def test_bem25d_solve_index_out_of_range(change, words):
    _raises_value_error(lambda: _solve(**change), *words)


def test_bem25d_solve_elements_and_domains_out_of_range():
    args = _solve_args()
    for bad, words in ((9, ("elements[1][2]", "[0, 8]")), (-1, ("elements[1][2]", "-1"))):
        el = args["elements"].copy()
        el[1, 2] = bad
        _raises_value_error(lambda: _solve(elements=el), *words)
    dom = list(args["domains"][0])
    for bad, words in ((4, ("domains[0] element 3", "[0, 3]")), (-1, ("domains[0] element 3", "-1"))):
        d = dom.copy()
        d[4] = d[4][:3] + [bad]
        _raises_value_error(lambda: _solve(domains=[tuple(d)]), *words)
    d = dom.copy()
    d[5] = d[5][:2]
    _raises_value_error(lambda: _solve(domains=[tuple(d)]), "domains[0]", "same length")


def test_bem25d_solve_mesh_dict_names_the_key():
    args = _solve_args()
    mesh = {key: args.pop(key) for key in MESH_KEYS}
    del mesh["bc_cb"]
    _raises_value_error(lambda: _core.bem25d_solve(mesh, **args), "mesh.bc_cb is missing")
    mesh["bc_cb"] = "not an array"
    _raises_value_error(lambda: _core.bem25d_solve(mesh, **args), "mesh.bc_cb")


@pytest.mark.parametrize("n, repeats, words", [
    (-1, 1, ("n = -1",)), (0, 1, ("n = 0",)), (10**9, 1, ("n = 1000000000", "8192")),
    (4, 0, ("repeats = 0",)), (4, -3, ("repeats = -3",)),
])
def test_lu_benchmark_sizes(n, repeats, words):
    _raises_value_error(lambda: _core.bem25d_lu_benchmark(n, repeats), *words)


# --------------------------------------------------- time domain (Rust binding)


@pytest.fixture(scope="module")
def sim_args():
    """The arguments simulate() gives the core, for a short static run."""
    captured = {}

    class Capture:
        def __init__(self, *args):
            captured["args"] = args
            raise RuntimeError("captured")

    original = _core.TimeDomainSimulation
    _core.TimeDomainSimulation = Capture
    try:
        with pytest.raises(RuntimeError, match="captured"):
            td.simulate(V.Train((V.convurt_car("motor"),)), presets.convurt_track(), 0.0, duration=0.002,
                        progress=False, threads=1)
    finally:
        _core.TimeDomainSimulation = original
    return captured["args"]


@pytest.mark.parametrize("key, value, words", [
    ("threads", 3, ("threads = 3", "[0, 2]")),
    ("threads", -1, ("threads = -1", "[0, 2]")),
    ("output_every", 0, ("output_every = 0", "[1, ")),
    ("output_every", -5, ("output_every = -5", "[1, ")),
    ("max_newton_iterations", 0, ("max_newton_iterations = 0", "[1, ")),
    ("max_newton_iterations", 10**30, ("max_newton_iterations = 1000000000000000000000000000000",)),
    # A float where a count is expected is refused, not cast (1.0 included).
    ("threads", 1.0, ("threads = 1.0", "integer")),
    ("threads", 1.5, ("threads = 1.5", "integer")),
    ("output_every", float("nan"), ("output_every = nan", "integer")),
    ("max_newton_iterations", 1e30, ("max_newton_iterations = 1e+30", "integer")),
    ("constant_loads", 0.0, ("constant_loads = 0.0", "float")),
])
def test_time_domain_counts_out_of_range(sim_args, key, value, words):
    args = list(sim_args)
    args[5] = dict(args[5], **{key: value})
    _raises_value_error(lambda: _core.TimeDomainSimulation(*args), *words)


@pytest.mark.parametrize("arg, key, words", [
    (0, "rail_bending_stiffness", ("track parameter rail_bending_stiffness is missing",)),
    (2, "c_h", ("contact_table.c_h is missing",)),
    (5, "dt", ("dt is missing",)),
])
def test_time_domain_missing_keys_are_named(sim_args, arg, key, words):
    args = list(sim_args)
    args[arg] = {k: v for k, v in args[arg].items() if k != key}
    _raises_value_error(lambda: _core.TimeDomainSimulation(*args), *words)


@pytest.mark.parametrize("arg, key, value, words", [
    (0, "rail_bending_stiffness", "stiff", ("track parameter rail_bending_stiffness = stiff",)),
    (5, "speed", None, ("speed = None",)),
    (5, "rail_output_x", [1.0, 2.0], ("rail_output_x = [1.0, 2.0]",)),
])
def test_time_domain_wrong_types_are_named(sim_args, arg, key, value, words):
    args = list(sim_args)
    args[arg] = dict(args[arg], **{key: value})
    _raises_value_error(lambda: _core.TimeDomainSimulation(*args), *words)


def test_time_domain_reserve_and_advance_negative_counts(sim_args):
    sim = _core.TimeDomainSimulation(*sim_args)
    _raises_value_error(lambda: sim.reserve(-1), "n_records = -1")
    _raises_value_error(lambda: sim.advance(-1), "n_steps = -1")
    sim.advance(3)  # still usable
    assert sim.step == 3


@pytest.mark.parametrize("threads", ["two", 3, 0, -1, 1.5, True])
def test_simulate_threads_names_parameter_value_and_range(threads):
    msg = _raises_value_error(
        lambda: td.simulate(V.Train((V.convurt_car("motor"),)), presets.convurt_track(), 0.0,
                            duration=0.002, progress=False, threads=threads),
        "threads = ", repr(threads), "must be 1, 2 or None")
    assert "invalid literal" not in msg


# ---------------------------------------------------------------- FE track


def test_fe_track_response_point_off_the_rail():
    from railvib import track as tk

    params = tk._fe_params(presets.convurt_track(), 0.508, 10.16)
    for x in (-1.0, 11.0, float("nan")):
        _raises_value_error(lambda: _core.fe_track_receptance(params, np.array([10.0]), 5.0, np.array([x])),
                            "x = ", "[0, 10.16]")
        _raises_value_error(lambda: _core.fe_track_receptance(params, np.array([10.0]), x, np.array([5.0])),
                            "x = ")


# ------------------------------------------------ 2.5D FE section (Rust binding)


def _fe_args():
    """One 8-node quadrilateral, 1 m x 0.5 m (corners then mid-sides), steel-like."""
    nodes = np.array([[0, 0], [1, 0], [1, 0.5], [0, 0.5], [0.5, 0], [1, 0.25], [0.5, 0.5], [0, 0.25]], float)
    return dict(nodes=nodes, elements=[list(range(8))], element_materials=[0],
                materials=[(2.1e11, 0.3, 7850.0, 0.01)], beams=[(6, 1e6, 1e6, 1e9, 60.0, 0.01)],
                springs=[(2, -1, 1e8, 1e8, 1e8, 0.1)], masses=[(3, 10.0)], fixed=[(0, 2)])


def _fe(**change):
    args = _fe_args()
    args.update(change)
    return _core.Fe25dModel(**args)


def test_fe25d_model_accepts_the_valid_arguments():
    fe = _fe()
    raw, info = fe.solve(np.array([50.0]), [[0.5]], [(6, 2)], [(6, 2)])
    assert fe.n_dof == 8 * 3 - 1 and np.all(np.isfinite(raw[0])) and raw[0].size == 1


@pytest.mark.parametrize("change, words", [
    # negative indices were OverflowErrors, a spring's node_b below -1 was cast silently
    ({"elements": [[0, 1, 2, 3, 4, 5, 6, -1]]}, ("elements[0][7]", "-1", "[0, 7]")),
    ({"elements": [[0, 1, 2, 3, 4, 5, 6, 8]]}, ("elements[0][7]", "8", "[0, 7]")),
    ({"element_materials": [-1]}, ("element_materials[0]", "-1", "[0, 0]")),
    ({"element_materials": [1]}, ("element_materials[0]", "1", "[0, 0]")),
    ({"beams": [(-1, 1e6, 1e6, 1e9, 60.0, 0.01)]}, ("beams[0] node", "-1", "[0, 7]")),
    ({"springs": [(-1, -1, 1e8, 1e8, 1e8, 0.1)]}, ("springs[0] node_a", "-1", "[0, 7]")),
    ({"springs": [(2, -2, 1e8, 1e8, 1e8, 0.1)]}, ("springs[0] node_b", "-2", "-1: the ground")),
    ({"springs": [(2, 9, 1e8, 1e8, 1e8, 0.1)]}, ("springs[0] node_b", "9", "[0, 7]")),
    ({"masses": [(-3, 10.0)]}, ("masses[0] node", "-3", "[0, 7]")),
    ({"fixed": [(-1, 2)]}, ("fixed[0] node", "-1", "[0, 7]")),
    ({"fixed": [(0, 3)]}, ("fixed[0] component", "3", "[0, 2]")),
])
def test_fe25d_model_index_out_of_range(change, words):
    _raises_value_error(lambda: _fe(**change), *words)


@pytest.mark.parametrize("loads, outputs, words", [
    ([(-1, 2)], [(6, 2)], ("loads[0] node", "-1", "[0, 7]")),
    ([(6, -1)], [(6, 2)], ("loads[0] component", "-1", "[0, 2]")),
    ([(6, 2)], [(8, 2)], ("outputs[0] node", "8", "[0, 7]")),
])
def test_fe25d_solve_index_out_of_range(loads, outputs, words):
    fe = _fe()
    _raises_value_error(lambda: fe.solve(np.array([50.0]), [[0.5]], loads, outputs), *words)

"""The coupling kernels never return inf or NaN: bad input is a ValueError naming
it, an overflow of finite inputs a NonFiniteResultError saying where and why, on
both coupling paths (rank-1 and full N x N); band levels never hold -inf silently."""

import sys
from types import SimpleNamespace

import numpy as np
import pytest

from railvib import RailvibError, hybrid, spectra
from railvib.errors import NonFiniteResultError
from test_hybrid_chain import DecayingWaveGround


@pytest.fixture
def spectra_case():
    rng = np.random.default_rng(7)
    n_s, n_f, n_r = 4, 12, 3
    F = rng.normal(size=(n_s, n_f)) + 1j * rng.normal(size=(n_s, n_f))  # N/Hz
    Y = 1e-8 * (rng.normal(size=(n_r, n_s, n_f)) + 1j * rng.normal(size=(n_r, n_s, n_f)))  # m/s/N
    return F, Y, 2.0


def test_the_error_is_a_railvib_numerical_failure():
    assert issubclass(NonFiniteResultError, RailvibError)
    assert not issubclass(NonFiniteResultError, ValueError)  # the CLI reports it as a numerical failure


@pytest.mark.parametrize("method", ["rank1", "full"])
def test_huge_forces_raise_the_same_clear_error_on_both_paths(spectra_case, method):
    F, Y, T = spectra_case
    with pytest.raises(NonFiniteResultError) as err:
        hybrid.receiver_psd(1e200 * F, Y, T, method=method)
    text = str(err.value)
    # Where (every frequency of every receiver here) and the likely cause.
    assert f"at {F.shape[1]} of {F.shape[1]} frequency indices (0, 1, 2, 3, 4, ...)" in text
    assert "receivers 0, 1, 2" in text
    assert "largest |F| = " in text and "e+200 N/Hz" in text and "float64 range" in text


def test_both_paths_agree_where_the_psd_is_representable(spectra_case):
    # |F| ~ 1e160: the N x N products F_i F_j (1e320) overflow, the PSD (~1e304)
    # does not; the full path scales F so that it gives the rank-1 answer.
    F, Y, T = spectra_case
    rank1 = hybrid.receiver_psd(1e160 * F, Y, T)
    full = hybrid.receiver_psd(1e160 * F, Y, T, method="full", chunk=5)
    assert np.all(np.isfinite(rank1)) and rank1.max() > 1e300
    np.testing.assert_allclose(full, rank1, rtol=1e-10)
    # The power-of-two scaling is exact: ordinary forces give the unscaled numbers.
    np.testing.assert_allclose(hybrid.receiver_psd(F, Y, T, method="full"), hybrid.receiver_psd(F, Y, T),
                               rtol=1e-12)


def test_cross_spectral_matrix_overflow_names_the_sleeper_pairs(spectra_case):
    F, _, T = spectra_case
    G = F.copy()
    G[2, 5] *= 1e200  # only sleeper 2 at frequency 5
    with pytest.raises(NonFiniteResultError, match=r"at 1 of 12 frequency indices \(5\), sleeper pairs "
                                                   r"\(i, j\) \(2, 2\)"):
        hybrid.cross_spectral_matrix(G, T)


def test_only_the_bad_frequencies_and_receivers_are_listed(spectra_case):
    F, Y, T = spectra_case
    Z = Y.copy()
    Z[1, :, 3] *= 1e200  # receiver 1 overflows at frequencies 3 and 7 only
    Z[1, :, 7] *= 1e200
    for method in ("rank1", "full"):
        with pytest.raises(NonFiniteResultError, match=r"at 2 of 12 frequency indices \(3, 7\), receivers 1;"):
            hybrid.receiver_psd(F, Z, T, method=method)
    # The helper itself: one bad element of one row is reported, not "[]".
    result = np.ones((3, 12))
    result[2, 9] = np.inf
    with pytest.raises(NonFiniteResultError, match=r"at 1 of 12 frequency indices \(9\), receivers 2"):
        hybrid._finite_result(result, "test")
    many = np.full((2, 12), np.nan)
    with pytest.raises(NonFiniteResultError, match=r"indices \(0, 1, 2, 3, 4, \.\.\.\), receivers 0, 1"):
        hybrid._finite_result(many, "test")


def test_nan_input_is_bad_input_naming_it(spectra_case):
    F, Y, T = spectra_case
    Z = Y.copy()
    Z[2, 1, 6] = np.nan
    for method in ("rank1", "full"):
        with pytest.raises(ValueError, match=r"Y: must contain only finite values; 1 of 144 .* \(2, 1, 6\)"):
            hybrid.receiver_psd(F, Z, T, method=method)
    G = F.copy()
    G[0, 0] = np.inf
    with pytest.raises(ValueError, match=r"F: must contain only finite values"):
        hybrid.receiver_spectrum(G, Y)


@pytest.mark.parametrize("T", [5e-324, 1e-310, 0.0, -1.0, np.inf, np.nan, None, "2 s"])
def test_averaging_time_must_be_a_positive_normal_float(spectra_case, T):
    F, Y, _ = spectra_case
    with pytest.raises(ValueError, match=r"^T = "):
        hybrid.receiver_psd(F, Y, T)
    with pytest.raises(ValueError, match=r"^T = "):
        hybrid.receiver_psd(F, Y, T, method="full")
    with pytest.raises(ValueError, match=r"^T = "):
        hybrid.cross_spectral_matrix(F, T)


def test_smallest_normal_averaging_time_is_accepted(spectra_case):
    F, Y, _ = spectra_case
    T = sys.float_info.min
    psd = hybrid.receiver_psd(F, Y, T)
    assert np.all(np.isfinite(psd))
    np.testing.assert_allclose(psd * T, hybrid.receiver_psd(F, Y, 1.0), rtol=1e-12)


@pytest.mark.parametrize("which, bad, match", [
    ("F", [], r"^F = 'array of shape \(0,\)': must be 2-dimensional"),
    ("F", np.zeros((4, 0)), r"^F = 'array of shape \(4, 0\)': must not be empty"),
    ("F", np.array([["a", "b"]]), r"^F = 'array of shape \(1, 2\) and dtype <U1': must be a real or complex"),
    ("F", "force", r"^F = .*must be a real or complex numeric array"),
    ("F", [[1.0, object()]], r"^F = .*dtype object.*must hold only real or complex numbers"),
    ("F", [[1.0, 2.0], [3.0]], r"^F = .*must be a rectangular numeric array"),
    ("F", np.zeros((1, 4, 12)), r"^F = 'array of shape \(1, 4, 12\)': must be 2-dimensional"),
    ("Y", np.zeros((3, 4, 0)), r"^Y = 'array of shape \(3, 4, 0\)': must not be empty"),
    ("Y", np.full((3, 4, 12), "x"), r"^Y = .*must be a real or complex numeric array"),
    ("Y", np.zeros(12), r"^Y = 'array of shape \(12,\)': needs at least 2 dimensions"),
    ("Y", None, r"^Y = None: must be an array of spectra"),
])
def test_empty_string_and_misshapen_arrays_name_the_parameter(spectra_case, which, bad, match):
    F, Y, T = spectra_case
    args = {"F": F, "Y": Y, which: bad}
    for method in ("rank1", "full"):
        with pytest.raises(ValueError, match=match):
            hybrid.receiver_psd(args["F"], args["Y"], T, method=method)
    with pytest.raises(ValueError, match=match):
        hybrid.receiver_spectrum(args["F"], args["Y"])
    if which == "F":
        with pytest.raises(ValueError, match=match):
            hybrid.cross_spectral_matrix(bad, T)


def test_cross_spectral_matrix_input_is_checked(spectra_case):
    F, Y, T = spectra_case
    S = hybrid.cross_spectral_matrix(F, T)
    np.testing.assert_allclose(hybrid.receiver_psd(None, Y, method="full", S_FF=S), hybrid.receiver_psd(F, Y, T),
                               rtol=1e-10)
    with pytest.raises(ValueError, match=r"^S_FF = 'array of shape \(12, 16\)': must be 3-dimensional"):
        hybrid.receiver_psd(None, Y, method="full", S_FF=S.reshape(12, 16))
    with pytest.raises(ValueError, match=r"^S_FF = .*must be a real or complex numeric array"):
        hybrid.receiver_psd(None, Y, method="full", S_FF=np.full(S.shape, "s"))
    with pytest.raises(NonFiniteResultError, match=r"receiver_psd \(S_FF\).*largest \|S_FF\|"):
        hybrid.receiver_psd(None, Y * 1e200, method="full", S_FF=S * 1e200)


# ---------------------------------------------------------------------------
# Band levels
# ---------------------------------------------------------------------------


def test_a_band_without_a_spectral_line_is_refused_not_minus_inf():
    f = 2.0 + 0.5 * np.arange(40)  # 2 .. 21.5 Hz at 0.5 Hz
    bands = spectra.third_octave_bands(1.0, 16.0)  # 1 .. 1.6 Hz lie below the lines, 2 Hz holds 2.0
    psd = np.ones((2, f.size))
    for levels in (hybrid.band_velocity_levels, hybrid.band_acceleration_levels):
        with pytest.raises(ValueError, match=r"^bands: 3 of 13 third-octave bands hold no frequency of the "
                                             r"spectrum \(nominal centres 1 Hz, 1.25 Hz, 1.6 Hz\).*0.5 Hz"):
            levels(f, psd, bands)
    # Between two lines (a band narrower than the spacing) too.
    coarse = np.arange(1, 60) * 4.0
    with pytest.raises(ValueError, match=r"nominal centres 5 Hz, 6.3 Hz, 10 Hz"):
        hybrid.band_velocity_levels(coarse, np.ones(coarse.size), spectra.third_octave_bands(4.0, 16.0))
    np.testing.assert_array_equal(spectra.bands_without_frequencies(f, bands), [0, 1, 2])
    good = hybrid.band_velocity_levels(f, psd, spectra.third_octave_bands(2.0, 16.0))
    assert np.all(np.isfinite(good))


def test_band_power_keeps_precision_far_below_the_total():
    # A PSD falling by 400 dB over the range: the top bands' power is ~1e-40 of the
    # total, lost entirely (0, i.e. -inf dB) as a difference of running totals.
    f = np.linspace(1.0, 300.0, 3000)
    psd = 10.0 ** (-f / 7.5)
    bands = spectra.third_octave_bands(2.0, 250.0)
    power = spectra.band_power(f, psd, bands)
    assert np.all(power > 0)
    # Independent reference: the exact integral of the exponential over each band
    # (the piecewise-linear interpolant differs by < 0.1 % at this resolution).
    a = np.log(10.0) / 7.5
    exact = (np.exp(-a * bands.lower) - np.exp(-a * bands.upper)) / a
    np.testing.assert_allclose(power, exact, rtol=2e-3)


def _short_passby(n=512, dt=1e-3, amplitude=1e3):
    t = np.arange(n) * dt
    x = np.arange(3) * 0.6
    rng = np.random.default_rng(3)
    return SimpleNamespace(time=t, sleeper_force=amplitude * rng.normal(size=(x.size, n)), sleeper_positions=x)


class CountingGround(DecayingWaveGround):
    calls = 0

    def transfer_receptance(self, f, x, y, component="zz"):
        CountingGround.calls += 1
        return super().transfer_receptance(f, x, y, component)


def test_receiver_response_refuses_bands_without_lines_before_the_ground():
    # 512 samples at 1 ms, padded to 1024: lines 0.977 Hz apart.  The 1.25 and 1.6 Hz
    # bands (1.12-1.78 Hz) hold none and lie below the first line of the range (-inf
    # dB before), the 2.5 Hz band (2.24-2.82 Hz) lies between two lines.
    CountingGround.calls = 0
    with pytest.raises(ValueError, match=r"^bands: 3 of 5 .*nominal centres 1.25 Hz, 1.6 Hz, 2.5 Hz\); the "
                                         r"spectrum has 2 lines from 1.953 to 2.93 Hz at spacing 0.977 Hz"):
        hybrid.receiver_response(_short_passby(), CountingGround(), [(0.0, 5.0)], fmin=1.25, fmax=3.15)
    assert CountingGround.calls == 0
    res = hybrid.receiver_response(_short_passby(), CountingGround(), [(0.0, 5.0)], fmin=4.0, fmax=12.5)
    assert np.all(np.isfinite(res.band_levels)) and CountingGround.calls > 0


def test_receiver_response_outputs_are_finite_or_an_error():
    ground, receivers = DecayingWaveGround(), [(0.0, 5.0), (1.0, 10.0)]
    res = hybrid.receiver_response(_short_passby(), ground, receivers, fmin=4.0, fmax=100.0)
    for name in ("psd", "band_levels", "velocity", "mobility"):
        assert np.all(np.isfinite(getattr(res, name))), name
    assert np.all(np.isfinite(res.band_acceleration_levels())) and np.all(np.isfinite(res.overall_levels))
    with pytest.raises(NonFiniteResultError, match=r"receiver_response: velocity PSD: .*receivers 0, 1;"
                                                   r".*float64 range"):
        hybrid.receiver_response(_short_passby(amplitude=1e200), ground, receivers, fmin=4.0, fmax=100.0)
    with pytest.raises(NonFiniteResultError, match=r"band levels are -inf \(zero power\) in 15 of 15 bands"
                                                   r".*receivers 0, 1"):
        hybrid.receiver_response(_short_passby(amplitude=0.0), ground, receivers, fmin=4.0, fmax=100.0)

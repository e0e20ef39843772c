"""railvib.spectra: third-octave bands, band power, decibels, PSD/CSD.

Independent references:
- IEC 61260-1:2014 (base-10 system): exact mid-band frequencies
  f_m = 1000 * 10^(x/10) Hz, band edges f_m * 10^(-+1/20), and the nominal
  mid-band frequencies and five-figure exact values typed below from the
  standard's table (1 Hz to 250 Hz);
- analytic integrals of flat and linear PSDs;
- Parseval: the mean square of a sine of amplitude A is A^2 / 2, of white
  noise its variance; a pure delay gives the cross-spectrum phase -omega tau.
"""

import math
import warnings

import numpy as np
import pytest

from railvib import spectra

# IEC 61260-1, nominal mid-band frequencies of the third-octave bands, 1-250 Hz.
NOMINAL_1_TO_250 = [
    1, 1.25, 1.6, 2, 2.5, 3.15, 4, 5, 6.3, 8,
    10, 12.5, 16, 20, 25, 31.5, 40, 50, 63, 80,
    100, 125, 160, 200, 250,
]
# IEC 61260-1, exact mid-band frequencies (base 10) as tabulated to five figures, Hz.
EXACT_1_TO_250 = [
    1.0000, 1.2589, 1.5849, 1.9953, 2.5119, 3.1623, 3.9811, 5.0119, 6.3096, 7.9433,
    10.000, 12.589, 15.849, 19.953, 25.119, 31.623, 39.811, 50.119, 63.096, 79.433,
    100.00, 125.89, 158.49, 199.53, 251.19,
]


# ---------------------------------------------------------------- bands


def test_third_octave_centres_and_edges_match_iec_61260_base10():
    bands = spectra.third_octave_bands(1, 250)
    x = np.arange(-30, -5)  # band numbers of 1 Hz ... 250 Hz relative to 1 kHz
    exact = 1000.0 * 10.0 ** (x / 10.0)
    np.testing.assert_allclose(bands.centre, exact, rtol=1e-13)
    np.testing.assert_allclose(bands.lower, exact * 10.0 ** (-1 / 20), rtol=1e-13)
    np.testing.assert_allclose(bands.upper, exact * 10.0 ** (1 / 20), rtol=1e-13)
    # the five-figure values printed in the standard
    np.testing.assert_allclose(bands.centre, EXACT_1_TO_250, rtol=5e-5)
    # nominal labels
    assert bands.nominal.tolist() == pytest.approx(NOMINAL_1_TO_250, rel=1e-12)
    np.testing.assert_allclose(spectra.nominal_frequency(bands.centre), NOMINAL_1_TO_250,
                               rtol=1e-12)
    # edges: contiguous, geometric mean = centre, width ratio 10^(1/10)
    np.testing.assert_allclose(bands.upper[:-1], bands.lower[1:], rtol=1e-13)
    np.testing.assert_allclose(np.sqrt(bands.lower * bands.upper), bands.centre, rtol=1e-13)
    np.testing.assert_allclose(bands.upper / bands.lower, 10 ** 0.1, rtol=1e-13)
    np.testing.assert_allclose(bands.bandwidth, bands.upper - bands.lower)
    # edges to five figures: 1 Hz band 0.89125-1.1220 Hz, 250 Hz band 223.87-281.84 Hz
    np.testing.assert_allclose([bands.lower[0], bands.upper[0], bands.lower[-1], bands.upper[-1]],
                               [0.89125, 1.1220, 223.87, 281.84], rtol=5e-5)


@pytest.mark.parametrize("fmin, fmax, first, last, count", [
    (20, 250, 20, 250, 12),
    (1.25, 1.25, 1.25, 1.25, 1),
    (4, 80, 4, 80, 14),
    (0.1, 1, 0.1, 1, 11),
    (800, 1250, 800, 1250, 3),
    (1.3, 240, 1.6, 200, 22),     # limits between nominal centres: only bands inside
])
def test_band_selection_by_nominal_centre(fmin, fmax, first, last, count):
    bands = spectra.third_octave_bands(fmin, fmax)
    assert bands.centre.size == count
    assert bands.nominal[0] == pytest.approx(first)
    assert bands.nominal[-1] == pytest.approx(last)


def test_nominal_labels_across_decades():
    # 8 -> 10 and 0.8 -> 1 must roll over the decade, 31.5 is printed with its decimal
    centres = 1000.0 * 10.0 ** (np.arange(-41, 2) / 10.0)
    nominal = spectra.nominal_frequency(centres)
    mantissas = [1, 1.25, 1.6, 2, 2.5, 3.15, 4, 5, 6.3, 8]
    expected = [mantissas[(x + 40) % 10] * 10.0 ** ((x + 40) // 10 - 1) for x in range(-41, 2)]
    np.testing.assert_allclose(nominal, expected, rtol=1e-12)
    # nominal within 2.5 % of exact (the rounding of the IEC series)
    assert np.all(np.abs(nominal / centres - 1) < 0.025)


# ---------------------------------------------------------------- energy


def test_flat_psd_band_power_is_psd_times_bandwidth_and_sums_to_total():
    level = 3.7e-4  # units^2/Hz
    f = np.linspace(0.5, 400.0, 2001)
    psd = np.full_like(f, level)
    bands = spectra.third_octave_bands(1, 250)
    power = spectra.band_power(f, psd, bands)
    np.testing.assert_allclose(power, level * (bands.upper - bands.lower), rtol=1e-12)
    # band by band energy conservation: the sum is the integral over the covered range
    total = level * (bands.upper[-1] - bands.lower[0])
    assert power.sum() == pytest.approx(total, rel=1e-12)
    # the same on a coarse grid whose points do not fall on band edges
    f_coarse = np.array([0.5, 7.3, 60.0, 401.0])
    power_coarse = spectra.band_power(f_coarse, np.full(4, level), bands)
    np.testing.assert_allclose(power_coarse, power, rtol=1e-12)
    # levels: 10 log10(S * B / ref^2)
    ref = 2e-5
    np.testing.assert_allclose(
        spectra.band_levels(f, psd, bands, ref),
        10 * np.log10(level * bands.bandwidth / ref**2), rtol=0, atol=1e-10)


def test_band_power_nonuniform_grid_linear_psd_exact():
    rng = np.random.default_rng(7)
    f = np.sort(np.concatenate([[0.2, 500.0], rng.uniform(0.2, 500.0, 300)]))
    a, b = 2.0e-3, 5.0e-5  # psd = a + b f, units^2/Hz
    psd = a + b * f
    bands = spectra.third_octave_bands(1, 250)
    lo, up = bands.lower, bands.upper
    analytic = a * (up - lo) + 0.5 * b * (up**2 - lo**2)
    np.testing.assert_allclose(spectra.band_power(f, psd, bands), analytic, rtol=1e-11)
    # several spectra at once along the last axis
    stacked = np.stack([psd, 2 * psd, np.zeros_like(psd)])
    out = spectra.band_power(f, stacked, bands)
    assert out.shape == (3, bands.centre.size)
    np.testing.assert_allclose(out[1], 2 * analytic, rtol=1e-11)
    assert np.all(out[2] == 0)


def test_band_power_counts_only_the_covered_part_of_a_band():
    f = np.array([10.0, 100.0])
    bands = spectra.third_octave_bands(8, 10)   # 8 Hz band wholly below, 10 Hz band straddles 10
    power = spectra.band_power(f, np.array([1.0, 1.0]), bands)
    assert power[0] == 0.0
    assert power[1] == pytest.approx(bands.upper[1] - 10.0, rel=1e-12)


def test_band_power_converges_for_a_curved_psd():
    # S(f) = f^-2: band integral 1/l - 1/u; the piecewise-linear rule converges as 1/n^2
    bands = spectra.third_octave_bands(1, 250)
    exact = 1 / bands.lower - 1 / bands.upper
    errors = []
    for n in (200, 400, 800):
        f = np.geomspace(0.5, 300, n)
        errors.append(np.max(np.abs(spectra.band_power(f, f**-2.0, bands) / exact - 1)))
    assert errors[-1] < 1e-4
    assert errors[0] / errors[1] == pytest.approx(4, rel=0.1)


# ---------------------------------------------------------------- decibels


def test_db_helpers_with_references():
    assert spectra.VELOCITY_REF == 1e-9
    assert spectra.ROUGHNESS_REF == 1e-6
    assert spectra.FORCE_REF == 1.0
    assert spectra.ACCELERATION_REF == 1e-6
    assert spectra.VELOCITY_REF_5E8 == 5e-8
    # power: 1 um rms roughness is 0 dB re 1 um, 10 um is 20 dB
    assert spectra.db_power(1e-12, spectra.ROUGHNESS_REF) == pytest.approx(0, abs=1e-12)
    assert spectra.db_power(1e-10, spectra.ROUGHNESS_REF) == pytest.approx(20, abs=1e-12)
    assert spectra.db_power(4.0, 1.0) == pytest.approx(20 * math.log10(2), abs=1e-12)
    # amplitude: |3 + 4j| = 5; 1 mm/s is 120 dB re 1e-9 m/s and 86.02 dB re 5e-8 m/s
    assert spectra.db_amplitude(3 + 4j, 5.0) == pytest.approx(0, abs=1e-12)
    assert spectra.db_amplitude(1e-3, spectra.VELOCITY_REF) == pytest.approx(120, abs=1e-10)
    assert spectra.db_amplitude(1e-3, spectra.VELOCITY_REF_5E8) == pytest.approx(
        120 - 20 * math.log10(50), abs=1e-10)
    # power and amplitude agree for a mean square = amplitude^2
    amp = np.array([1e-7, 3e-4, 2.0])
    np.testing.assert_allclose(spectra.db_power(amp**2, 1e-6), spectra.db_amplitude(amp, 1e-6))
    # inverse
    levels = np.array([-20.0, 0.0, 63.5])
    np.testing.assert_allclose(spectra.db_power(spectra.from_db_power(levels, 1e-9), 1e-9), levels)
    assert spectra.from_db_power(20.0, 1e-6) == pytest.approx(1e-10, rel=1e-12)
    # zero power is -inf (no energy), not an error or a NaN
    assert spectra.db_power(0.0, 1.0) == -np.inf


def test_energy_sum_of_levels_by_hand():
    # two equal incoherent sources: +10 log10(2) = +3.01 dB
    assert spectra.energy_sum_db([70.0, 70.0]) == pytest.approx(73.0103, abs=1e-4)
    # 60 dB and 50 dB: 60 + 10 log10(1.1) = 60.41 dB
    assert spectra.energy_sum_db([60.0, 50.0]) == pytest.approx(60.4139, abs=1e-4)
    # over the last axis by default, per row; any axis, or all with axis=None
    rows = np.array([[60.0, 50.0], [70.0, 70.0]])
    np.testing.assert_allclose(spectra.energy_sum_db(rows), [60.4139, 73.0103], atol=1e-4)
    np.testing.assert_allclose(spectra.energy_sum_db(rows, axis=0),
                               [70.0 + 10 * math.log10(1.1), 70.0 + 10 * math.log10(1.01)])
    assert spectra.energy_sum_db(rows, axis=None) == pytest.approx(
        10 * math.log10(10**6 + 10**5 + 2 * 10**7), abs=1e-12)
    # the sum is reference-free: shifting every level shifts the sum alike
    assert spectra.energy_sum_db([60.0 - 34.0, 50.0 - 34.0]) == pytest.approx(60.4139 - 34.0, abs=1e-4)
    # -inf (no energy) adds nothing; nothing at all is -inf, never NaN or a warning
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert spectra.energy_sum_db([60.0, -np.inf]) == pytest.approx(60.0, abs=1e-12)
        assert spectra.energy_sum_db([-np.inf, -np.inf]) == -np.inf
        assert spectra.energy_sum_db(np.empty(0)) == -np.inf


# ---------------------------------------------------------------- PSD / CSD


def test_psd_of_a_sine_has_its_mean_square():
    fs, amplitude, f0 = 1024.0, 3.0, 50.0
    t = np.arange(int(64 * fs)) / fs
    x = amplitude * np.sin(2 * np.pi * f0 * t + 0.3)
    f, pxx = spectra.psd(x, fs, nperseg=2048)
    df = f[1] - f[0]
    mean_square = np.sum(pxx) * df
    assert mean_square == pytest.approx(amplitude**2 / 2, rel=1e-3)
    assert f[np.argmax(pxx)] == pytest.approx(f0, abs=df)
    # one-sided: essentially all the power within a few bins of f0 (Hann leakage)
    near = np.abs(f - f0) <= 3 * df
    assert np.sum(pxx[near]) * df == pytest.approx(amplitude**2 / 2, rel=1e-3)


def test_psd_of_white_noise_is_two_variance_over_fs():
    rng = np.random.default_rng(1)
    fs, sigma = 500.0, 2.0
    x = rng.normal(0, sigma, 2**17)
    f, pxx = spectra.psd(x, fs, nperseg=1024)
    inner = (f > 5) & (f < fs / 2 - 5)
    assert np.mean(pxx[inner]) == pytest.approx(2 * sigma**2 / fs, rel=0.03)
    assert np.sum(pxx) * (f[1] - f[0]) == pytest.approx(np.var(x), rel=0.03)


def test_csd_conjugates_the_first_signal():
    # y(t) = x(t - tau): S_xy = E[conj(X) Y] = S_xx exp(-j omega tau)
    rng = np.random.default_rng(3)
    fs, delay = 1000.0, 5
    x = rng.normal(size=2**16 + delay)
    y = np.roll(x, delay)
    x, y = x[delay:], y[delay:]
    f, pxy = spectra.csd(x, y, fs, nperseg=1024)
    _, pxx = spectra.psd(x, fs, nperseg=1024)
    band = (f > 10) & (f < 100)
    expected_phase = -2 * np.pi * f[band] * delay / fs
    np.testing.assert_allclose(np.angle(pxy[band] * np.exp(-1j * expected_phase)), 0, atol=0.05)
    np.testing.assert_allclose(np.abs(pxy[band]) / pxx[band], 1, atol=0.05)
    # auto-spectrum through csd is the PSD
    _, pxx2 = spectra.csd(x, x, fs, nperseg=1024)
    np.testing.assert_allclose(pxx2.real, pxx, rtol=1e-12)


# ---------------------------------------------------------------- bad input


@pytest.mark.parametrize("call, name", [
    (lambda: spectra.third_octave_bands(-1, 10), "fmin"),
    (lambda: spectra.third_octave_bands(0, 10), "fmin"),
    (lambda: spectra.third_octave_bands(1, float("nan")), "fmax"),
    (lambda: spectra.third_octave_bands(100, 10), "fmax"),
    (lambda: spectra.third_octave_bands(1.3, 1.5), "fmin"),   # no centre in range
    (lambda: spectra.band_power([1, 1, 2], [1, 1, 1], spectra.third_octave_bands(1, 2)), "f"),
    (lambda: spectra.band_power([1, 2, 3], [1, 1], spectra.third_octave_bands(1, 2)),
     "psd_values"),
    (lambda: spectra.band_power([1, 2, 3], [1, np.nan, 1], spectra.third_octave_bands(1, 2)),
     "psd_values"),
    (lambda: spectra.band_power([-1, 2, 3], [1, 1, 1], spectra.third_octave_bands(1, 2)), "f"),
    (lambda: spectra.band_power([], [], spectra.third_octave_bands(1, 2)), "f"),
    (lambda: spectra.db_power(1.0, 0.0), "reference"),
    (lambda: spectra.db_amplitude(1.0, -1e-9), "reference"),
    (lambda: spectra.from_db_power(1.0, float("inf")), "reference"),
    (lambda: spectra.psd(np.ones(64), 0.0), "fs"),
    (lambda: spectra.psd(np.array([1.0, np.inf, 2.0]), 10.0), "x"),
    (lambda: spectra.psd(np.array([]), 10.0), "x"),
    (lambda: spectra.csd(np.ones(8), np.array([1.0, np.nan]), 10.0), "y"),
])
def test_bad_input_raises_value_error_naming_the_parameter(call, name):
    with pytest.raises(ValueError) as info:
        call()
    assert str(info.value).startswith((f"{name} =", f"{name}:")), str(info.value)


@pytest.mark.parametrize("shape", [(4, 6884), (3, 1001), (1000,), (2, 5, 64)])
def test_one_segment_psd_equals_scipy_welch(shape):
    # railvib computes the whole-record Hann periodogram itself (a run's figures need no
    # scipy.signal); independent reference: scipy's Welch with its defaults
    from scipy import signal

    x = 7.0 * np.random.default_rng(3).standard_normal(shape) + 3.0
    f_ref, p_ref = signal.welch(x, fs=1e4, window="hann", nperseg=shape[-1], scaling="density", axis=-1)
    f, p = spectra.psd(x, 1e4, nperseg=shape[-1])
    np.testing.assert_array_equal(f, f_ref)
    assert p.shape == p_ref.shape and np.max(np.abs(p - p_ref)) < 1e-13 * np.max(p_ref)

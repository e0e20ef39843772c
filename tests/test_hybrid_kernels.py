"""Tests of the hybrid coupling kernels (railvib.hybrid, thesis ch. 2.3)."""

import numpy as np
import pytest
from scipy import signal

from railvib import hybrid, spectra

DT = 1.0e-3
N_TIME = 1500
N_FFT = 4096
N_SLEEPERS = 9


@pytest.fixture(scope="module")
def case():
    rng = np.random.default_rng(12)
    t = np.arange(N_TIME) * DT
    forces = 5e3 + 1e3 * rng.standard_normal((N_SLEEPERS, N_TIME))
    f, F = hybrid.force_spectra(t, forces, n_fft=N_FFT)
    # smooth "ground" mobilities for 3 receivers, real at DC / Nyquist (real impulse response)
    x = (np.arange(N_SLEEPERS) - N_SLEEPERS // 2) * 0.6
    ys = np.array([4.0, 6.0, 10.0])
    d = np.sqrt(x[None, :] ** 2 + ys[:, None] ** 2)[:, :, None]
    k = 2 * np.pi * f / 200.0
    Y = 2j * np.pi * f * 1e-9 * np.exp(-(1j + 0.05) * k * d) / np.sqrt(d)
    Y[..., -1] = Y[..., -1].real
    return dict(t=t, forces=forces, f=f, F=F, Y=Y, T=hybrid.record_duration(t))


def test_spectra_scaling_is_dt_times_dft_with_sqrt2_inside_band(case):
    # independent: direct DFT sum of one record
    x = case["forces"][2]
    f = case["f"]
    n = np.arange(N_TIME)
    k = np.array([0, 1, 37, N_FFT // 2])
    direct = DT * np.array([np.sum(x * np.exp(-2j * np.pi * kk * n / N_FFT)) for kk in k])
    scale = np.array([1.0, np.sqrt(2), np.sqrt(2), 1.0])
    np.testing.assert_allclose(case["F"][2, k], scale * direct, rtol=1e-10)
    assert f[1] == pytest.approx(1.0 / (N_FFT * DT))
    _, F2 = hybrid.force_spectra(case["t"], case["forces"], n_fft=N_FFT, sided="two")
    np.testing.assert_allclose(F2[2, k], direct, rtol=1e-10)


def test_spectra_in_blocks_and_from_polyphase_components_equal_the_plain_transform(case, monkeypatch):
    # independent: numpy's transform of the whole zero-padded, transposed array at once
    # (the layout force_spectra used to transform), scaled as the module docstring says
    x = case["forces"]
    plain = np.fft.rfft(np.pad(x, ((0, 0), (0, N_FFT - N_TIME))).T, axis=0).T * DT
    plain[:, 1:-1] *= np.sqrt(2.0)
    monkeypatch.setattr(hybrid, "FORCE_FFT_BLOCK", 4)  # 9 sleepers: blocks of 4, 4 and 1
    f, F = hybrid.force_spectra(case["t"], x, n_fft=N_FFT)
    assert np.max(np.abs(F - plain)) < 1e-12 * np.max(np.abs(plain))
    assert F.T.flags.c_contiguous  # frequency-major, as the coupling reads it
    # lines up to 411 of 2049: from 4 polyphase components of 1024 points (up to 512)
    lines = np.arange(37, 412)
    assert hybrid._polyphase_factor(N_FFT, 411) == 4 and hybrid._polyphase_factor(N_FFT, 600) == 2
    f_cut, F_cut = hybrid.force_spectra(case["t"], x, n_fft=N_FFT, lines=lines)
    assert np.array_equal(f_cut, f[lines])
    assert np.max(np.abs(F_cut - plain[:, lines])) < 1e-14 * np.max(np.abs(plain))
    monkeypatch.setattr(hybrid, "FORCE_POLYPHASE_MAX", 1)  # the full transform, cut
    assert np.array_equal(hybrid.force_spectra(case["t"], x, n_fft=N_FFT, lines=lines)[1], F[:, lines])
    f_one, F_one = hybrid.force_spectra(case["t"], x[2], n_fft=N_FFT, lines=slice(5, 9))
    assert np.array_equal(F_one, F[2, 5:9]) and np.array_equal(f_one, f[5:9])
    with pytest.raises(ValueError, match="lines.*2049"):
        hybrid.force_spectra(case["t"], x, n_fft=N_FFT, lines=[2049])


def test_force_psd_integrates_to_mean_square_over_T(case):
    S = hybrid.cross_spectral_matrix(case["F"][:3], case["T"])
    df = case["f"][1]
    ms = np.sum(case["forces"][:3] ** 2, axis=-1) * DT / case["T"]
    np.testing.assert_allclose(np.real(np.einsum("kii->ik", S)).sum(axis=-1) * df, ms, rtol=1e-12)
    # Hermitian, first index conjugated
    i, j = 0, 2
    np.testing.assert_allclose(S[:, i, j], np.conj(case["F"][i]) * case["F"][j] / case["T"])
    np.testing.assert_allclose(S[:, j, i], np.conj(S[:, i, j]))


def test_rank1_equals_full_nxn(case):
    p1 = hybrid.receiver_psd(case["F"], case["Y"], case["T"], method="rank1")
    p2 = hybrid.receiver_psd(case["F"], case["Y"], case["T"], method="full", chunk=300)
    assert p1.shape == (3, case["f"].size)
    assert np.max(np.abs(p2 - p1) / p1.max(axis=-1, keepdims=True)) < 1e-10
    # with an explicitly precomputed S_FF as well, one receiver
    S = hybrid.cross_spectral_matrix(case["F"], case["T"])
    p3 = hybrid.receiver_psd(None, case["Y"][1], method="full", S_FF=S)
    assert np.max(np.abs(p3 - p1[1]) / p1[1].max()) < 1e-10


def test_conjugation_convention_matters(case):
    # Y^T S conj(Y) (the other convention) is NOT the same as Y^H S Y here: the test can fail
    S = hybrid.cross_spectral_matrix(case["F"], case["T"])
    Y = case["Y"][0]
    wrong = np.real(np.einsum("if,fij,jf->f", Y, S, np.conj(Y)))
    right = hybrid.receiver_psd(case["F"], Y, case["T"])
    assert np.max(np.abs(wrong - right)) > 0.1 * right.max()


def test_parseval_receiver_velocity(case):
    psd = hybrid.receiver_psd(case["F"], case["Y"], case["T"])
    vel = hybrid.receiver_velocity(case["F"], case["Y"], N_FFT, DT)
    ms_time = np.sum(vel**2, axis=-1) * DT / case["T"]
    df = case["f"][1]
    np.testing.assert_allclose(psd.sum(axis=-1) * df, ms_time, rtol=1e-10)
    # and through the band integration of railvib.spectra over all bands (0.1 %)
    bands = spectra.third_octave_bands(0.1, 500.0)  # covers 0.089 Hz .. Nyquist
    total = spectra.band_power(case["f"], psd, bands).sum(axis=-1)
    np.testing.assert_allclose(total, ms_time, rtol=1e-3)


def test_receiver_velocity_is_convolution(case):
    # independent: a single sleeper with a pure delay mobility Y = exp(-i w tau) shifts the force
    delay = 25 * DT
    f = case["f"]
    Y = np.exp(-2j * np.pi * f * delay)[None, :]
    Y[:, -1] = Y[:, -1].real  # Nyquist bin of a real (band-limited) delay
    vel = hybrid.receiver_velocity(case["F"][:1], Y, N_FFT, DT)
    x = np.zeros(N_FFT)
    x[:N_TIME] = case["forces"][0]
    expected = np.roll(x, 25)
    assert np.max(np.abs(vel - expected)) < 1e-3 * np.max(np.abs(x))


def test_doubling_forces_raises_bands_by_6_02_db(case):
    bands = spectra.third_octave_bands(4.0, 250.0)
    p1 = hybrid.receiver_psd(case["F"], case["Y"], case["T"])
    p2 = hybrid.receiver_psd(2 * case["F"], case["Y"], case["T"])
    l1 = hybrid.band_velocity_levels(case["f"], p1, bands)
    l2 = hybrid.band_velocity_levels(case["f"], p2, bands)
    np.testing.assert_allclose(l2 - l1, 20 * np.log10(2.0), atol=1e-9)
    assert 20 * np.log10(2.0) == pytest.approx(6.0206, abs=1e-4)


def test_single_sleeper_reproduces_y2_f2_over_T(case):
    F1 = case["F"][3:4]
    Y1 = case["Y"][0, 3:4]
    p = hybrid.receiver_psd(F1, Y1, case["T"])
    np.testing.assert_allclose(p, np.abs(Y1[0]) ** 2 * np.abs(F1[0]) ** 2 / case["T"], rtol=1e-12)
    # two-sided spectra give half of it inside the band (the one-sided factor 2)
    _, F2 = hybrid.force_spectra(case["t"], case["forces"][3:4], n_fft=N_FFT, sided="two")
    p2 = hybrid.receiver_psd(F2, Y1, case["T"])
    np.testing.assert_allclose(p[1:-1], 2 * p2[1:-1], rtol=1e-12)


def test_harmonic_force_gives_known_rms(case):
    # independent closed form: a 40 Hz force of amplitude A through |Y| = y0 -> v_rms = y0 A / sqrt(2)
    n = 4000
    t = np.arange(n) * DT
    A = 1e4
    force = A * np.cos(2 * np.pi * 40.0 * t)  # 160 whole periods
    f, F = hybrid.force_spectra(t, force[None, :], n_fft=n)
    y0 = 3e-9
    Y = np.full((1, f.size), y0 * np.exp(-0.7j))
    Y[:, 0] = 0
    Y[:, -1] = Y[:, -1].real
    psd = hybrid.receiver_psd(F, Y, hybrid.record_duration(t))
    bands = spectra.third_octave_bands(40.0, 40.0)
    ms = spectra.band_power(f, psd, bands)[0]
    assert np.sqrt(ms) == pytest.approx(y0 * A / np.sqrt(2), rel=2e-3)
    level = hybrid.band_velocity_levels(f, psd, bands, reference=spectra.VELOCITY_REF_5E8)[0]
    assert level == pytest.approx(20 * np.log10(y0 * A / np.sqrt(2) / 5e-8), abs=0.02)


def test_averaged_csd_matches_scipy(case):
    x = case["forces"][:4]
    fs = 1.0 / DT
    f, S = hybrid.averaged_cross_spectral_matrix(x, fs, nperseg=256, noverlap=128)
    for i, j in [(0, 0), (1, 3), (3, 1), (2, 0)]:
        fr, c = signal.csd(x[i], x[j], fs=fs, nperseg=256, noverlap=128, window="hann",
                           detrend="constant", scaling="density")
        np.testing.assert_allclose(f, fr)
        np.testing.assert_allclose(S[:, i, j], c, rtol=1e-10, atol=1e-12 * np.abs(c).max())
    # realisations: average of per-realisation matrices
    x2 = case["forces"][4:8]
    _, Sa = hybrid.averaged_cross_spectral_matrix(x2, fs, nperseg=256, noverlap=128)
    _, Sboth = hybrid.averaged_cross_spectral_matrix(np.stack([x, x2]), fs, nperseg=256, noverlap=128)
    np.testing.assert_allclose(Sboth, 0.5 * (S + Sa), rtol=1e-10, atol=1e-12 * np.abs(S).max())


def test_averaged_psd_through_full_path(case):
    # a receiver PSD from the Welch S_FF equals the Welch PSD of the receiver signal built in time
    x = case["forces"][:3]
    fs = 1.0 / DT
    f, S = hybrid.averaged_cross_spectral_matrix(x, fs, nperseg=128)
    gains = np.array([1.0, -0.5, 2.0])  # frequency-independent real mobilities
    Y = np.repeat(gains[:, None], f.size, axis=1)
    p = hybrid.receiver_psd(None, Y, method="full", S_FF=S)
    _, ref = signal.welch(gains @ x, fs=fs, nperseg=128)
    np.testing.assert_allclose(p, ref, rtol=1e-10, atol=1e-12 * ref.max())


def test_levels_helpers():
    f = np.linspace(0, 100, 1001)
    psd = np.full(f.size, 1e-12)
    acc = hybrid.acceleration_psd(f, psd)
    np.testing.assert_allclose(acc[500], (2 * np.pi * 50.0) ** 2 * 1e-12)
    bands = spectra.third_octave_bands(10.0, 50.0)
    la = hybrid.band_acceleration_levels(f, psd, bands)
    ms = spectra.band_power(f, acc, bands)
    np.testing.assert_allclose(la, 10 * np.log10(ms / 1e-12))
    # thesis ch. 5: T = 22.5 s, train 60 m at 20 m/s -> t_v = 3 s -> +8.75 dB
    assert hybrid.passage_time(60.0, 20.0) == pytest.approx(3.0)
    assert hybrid.passage_time_correction_db(22.5, 60.0, 20.0) == pytest.approx(10 * np.log10(7.5))


def test_validation_messages(case):
    with pytest.raises(ValueError, match="n_fft"):
        hybrid.force_spectra(case["t"], case["forces"], n_fft=100)
    with pytest.raises(ValueError, match="time"):
        hybrid.force_spectra(np.r_[0.0, 1.0, 3.0], np.zeros((2, 3)))
    with pytest.raises(ValueError, match="Y"):
        hybrid.receiver_psd(case["F"], case["Y"][:, :3], case["T"])
    with pytest.raises(ValueError, match="method"):
        hybrid.receiver_psd(case["F"], case["Y"], case["T"], method="fast")
    with pytest.raises(ValueError, match="T"):
        hybrid.receiver_psd(case["F"], case["Y"], -1.0)
    with pytest.raises(ValueError, match="finite"):
        bad = case["Y"].copy()
        bad[0, 0, 5] = np.nan
        hybrid.receiver_psd(case["F"], bad, case["T"])



def test_threaded_rank1_sum_equals_one_call():
    """The rank-1 sum split into frequency chunks over threads gives the same
    numbers as one einsum, for one and for several receivers, with the
    mobilities stored sleeper-major (element-wise sum, same arithmetic) or
    frequency-major (one matrix-vector product per frequency, equal to
    rounding), and with a bin count that is not a whole number of chunks;
    workers is validated."""
    rng = np.random.default_rng(3)
    n_f = 30011
    F = rng.standard_normal((40, n_f)) + 1j * rng.standard_normal((40, n_f))
    Y = rng.standard_normal((3, 40, n_f)) + 1j * rng.standard_normal((3, 40, n_f))
    one = hybrid.receiver_spectrum(F, Y, workers=1)
    np.testing.assert_array_equal(one, np.einsum("rif,if->rf", Y, F))
    np.testing.assert_allclose(hybrid.receiver_spectrum(F, Y, workers=2), one, rtol=1e-14, atol=0)
    np.testing.assert_allclose(hybrid.receiver_spectrum(F, Y[1], workers=3), one[1], rtol=1e-14, atol=0)
    np.testing.assert_allclose(hybrid.receiver_psd(F, Y, 2.0, workers=2), np.abs(one) ** 2 / 2.0, rtol=1e-13)
    # Frequency-major storage (as ground_mobilities returns it): same logical array.
    Y_fm = np.ascontiguousarray(np.transpose(Y, (2, 0, 1))).transpose(1, 2, 0)
    assert Y_fm.strides[1] == Y_fm.itemsize and np.array_equal(Y_fm, Y)
    size = np.einsum("rif,if->rf", np.abs(Y), np.abs(F))  # size of the terms summed
    for workers in (1, 2):
        assert np.max(np.abs(hybrid.receiver_spectrum(F, Y_fm, workers=workers) - one) / size) < 1e-14
    assert np.max(np.abs(hybrid.receiver_spectrum(F, Y_fm[2]) - one[2]) / size[2]) < 1e-14
    with pytest.raises(ValueError, match="workers"):
        hybrid.receiver_spectrum(F, Y, workers=0)

"""Sensor models against their definitions: the encoder step, the velocity
filters' responses (closed forms and scipy's filters), the torque-sensor noise
statistics with fixed seeds, and the controller seeing the sensed values on both
plants while the log keeps the true ones."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

import lwrsim
from lwrsim import _core

TS = 1e-3
N = 7


class Scripted:
    """A plant whose state is a given function of time (the sensors' input)."""

    def __init__(self, q_of_t, qd0=0.0, tau_s_of_t=None):
        self.q_of_t, self.qd0, self.tau_s_of_t = q_of_t, qd0, tau_s_of_t or (lambda t: np.zeros(N))
        self.tau_max = np.full(N, 1e9)

    def reset(self, q0, qd0):
        self.t = 0.0

    def step(self, tau, dt):
        self.t += dt

    def measurement(self):
        qd = np.full(N, self.qd0) if self.t == 0.0 else np.zeros(N)
        return self.q_of_t(self.t), qd, np.zeros(N), self.tau_s_of_t(self.t)


class Hold:
    """A reference at rest (the scripted plant ignores the controller)."""

    duration = 1.0

    def evaluate(self, t):
        return np.zeros(N), np.zeros(N), np.zeros(N)


def sensed(plant, seconds, **sensors):
    zero = _core.PythonController(lambda t, m, r: np.zeros(N), N)
    return _core.simulate(Hold(), zero, plant, TS, seconds, sensors=sensors)


def test_encoder_quantisation_step():
    counts = 2**12
    step = 2 * np.pi / counts
    rng = np.random.default_rng(3)
    phase = rng.uniform(0, 1, N)
    log = sensed(Scripted(lambda t: np.sin(2 * np.pi * (t + phase))), 1.0, encoder_step=[step] * N)
    q, qs = log["q"], log["q_sensed"]
    counts_seen = qs / step
    np.testing.assert_allclose(counts_seen, np.round(counts_seen), rtol=0, atol=1e-9)  # whole counts
    assert np.abs(qs - q).max() <= step / 2 * (1 + 1e-12)
    np.testing.assert_array_equal(qs, step * np.round(q / step))
    # The error is spread over the whole step (uniform quantisation noise).
    assert np.abs(qs - q).max() > 0.45 * step
    assert np.std(qs - q) == pytest.approx(step / np.sqrt(12), rel=0.1)


def test_difference_and_first_order_low_pass_closed_form():
    """A ramp q = c t seen from rest: the backward difference is c from the
    second sample on; the low-pass gives c (1 - a^k), a = exp(-2π fc Ts)."""
    c = np.linspace(0.1, 0.7, N)
    ramp = Scripted(lambda t: c * t)
    diff = sensed(ramp, 0.2, velocity="difference")["qd_sensed"]
    np.testing.assert_allclose(diff[0], 0.0)
    np.testing.assert_allclose(diff[1:], np.tile(c, (200, 1)), rtol=1e-9)
    fc = 20.0
    low = sensed(ramp, 0.2, velocity="lowpass", velocity_fc=fc)["qd_sensed"]
    a = np.exp(-2 * np.pi * fc * TS)
    k = np.arange(201)[:, None]
    np.testing.assert_allclose(low, c * (1 - a**k), rtol=1e-9, atol=1e-12)


def test_butterworth_against_scipy_and_its_gain():
    fc, f_in = 30.0, 12.0
    rng = np.random.default_rng(5)
    amp = rng.uniform(0.05, 0.3, N)
    qd0 = 0.4
    plant = Scripted(lambda t: amp * np.sin(2 * np.pi * f_in * t) + qd0 * t, qd0=qd0)
    log = sensed(plant, 2.0, velocity="butterworth2", velocity_fc=fc)
    v, q = log["qd_sensed"], log["q"]
    d = np.diff(q, axis=0) / TS
    # scipy's design and filter, started at the steady state of the true q̇(0).
    b, a = signal.butter(2, fc, fs=1 / TS)
    zi = signal.lfilter_zi(b, a)
    for j in range(N):
        ref, _ = signal.lfilter(b, a, d[:, j], zi=zi * qd0)
        np.testing.assert_allclose(v[1:, j], ref, rtol=0, atol=1e-10)
    assert np.all(v[0] == qd0)
    # Closed form: the bilinear Butterworth gain |H| = 1/sqrt(1 + (tan(ωTs/2)/tan(π fc Ts))^4)
    # on the sinusoid (the difference of a sine at f_in has amplitude A |2 sin(ωTs/2)/Ts|).
    w = 2 * np.pi * f_in
    gain = 1 / np.sqrt(1 + (np.tan(w * TS / 2) / np.tan(np.pi * fc * TS)) ** 4)
    tail = v[1000:] - qd0
    measured = (tail.max(axis=0) - tail.min(axis=0)) / 2
    expected = amp * 2 * np.sin(w * TS / 2) / TS * gain
    np.testing.assert_allclose(measured, expected, rtol=2e-3)


def test_torque_noise_bias_and_filter_statistics():
    sigma = np.linspace(0.05, 0.5, N)
    bias = np.linspace(-1.0, 1.0, N)
    true_tau = lambda t: np.full(N, 3.0) * np.cos(t)  # noqa: E731
    samples = 20000
    plant = Scripted(lambda t: np.zeros(N), tau_s_of_t=true_tau)
    log = sensed(plant, (samples - 1) * TS, torque_noise=sigma.tolist(), torque_bias=bias.tolist(), seed=11)
    noise = log["tau_s_sensed"] - log["tau_s"] - bias
    assert noise.shape == (samples, N)
    # Mean within 4 standard errors, standard deviation within 4 % (its own
    # standard error is 0.5 % here), joints and samples uncorrelated.
    assert np.all(np.abs(noise.mean(axis=0)) < 4 * sigma / np.sqrt(samples))
    np.testing.assert_allclose(noise.std(axis=0), sigma, rtol=0.04)
    corr = np.corrcoef(noise.T)
    assert np.abs(corr - np.eye(N)).max() < 0.05
    lag1 = [np.corrcoef(noise[1:, j], noise[:-1, j])[0, 1] for j in range(N)]
    assert np.abs(lag1).max() < 0.05
    # Same seed, same noise; another seed, other noise.
    again = sensed(Scripted(lambda t: np.zeros(N), tau_s_of_t=true_tau), 0.5, torque_noise=sigma.tolist(), seed=11)
    np.testing.assert_allclose(again["tau_s_sensed"] - again["tau_s"], noise[:501], rtol=0, atol=1e-12)
    other = sensed(Scripted(lambda t: np.zeros(N), tau_s_of_t=true_tau), 0.5, torque_noise=sigma.tolist(), seed=12)
    assert not np.allclose(other["tau_s_sensed"], again["tau_s_sensed"])
    # Through a first-order low-pass, white noise keeps σ² (1 - a) / (1 + a).
    fc = 50.0
    a = np.exp(-2 * np.pi * fc * TS)
    flat = Scripted(lambda t: np.zeros(N))
    filt = sensed(flat, (samples - 1) * TS, torque_noise=sigma.tolist(), torque_fc=fc, seed=2)["tau_s_sensed"]
    np.testing.assert_allclose(filt[100:].std(axis=0), sigma * np.sqrt((1 - a) / (1 + a)), rtol=0.06)


def test_bad_sensor_settings_are_refused():
    plant = Scripted(lambda t: np.zeros(N))
    with pytest.raises(ValueError, match="velocity_fc"):
        sensed(plant, 0.1, velocity="lowpass")
    with pytest.raises(ValueError, match="Nyquist"):
        sensed(plant, 0.1, velocity="butterworth2", velocity_fc=600.0)
    with pytest.raises(ValueError, match=r"encoder_step\[2\] \(joint 3\)"):
        sensed(plant, 0.1, encoder_step=[1e-3, 1e-3, 0.0, 1e-3, 1e-3, 1e-3, 1e-3])
    with pytest.raises(ValueError, match="unknown key"):
        sensed(plant, 0.1, encoder_counts=[1] * N)


@pytest.mark.parametrize("plant", ["analytic", "mujoco"])
def test_controller_sees_sensed_values_on_both_plants(plant):
    seen = []

    def pd(t, m, ref):
        seen.append((m.q.copy(), m.qd.copy(), m.tau_s.copy()))
        return lwrsim.Robot.load().gravity(m.q) + 600.0 * (ref.q - m.q) + 40.0 * (ref.qd - m.qd)

    r = lwrsim.run(
        "joint",
        plant=plant,
        controller=pd,
        timing__duration=0.3,
        sensors__encoder_counts=4096,
        sensors__velocity="butterworth2",
        sensors__velocity_fc=80.0,
        sensors__torque_noise=0.3,
        sensors__seed=4,
    )
    arr = r.arrays
    step = 2 * np.pi / 4096
    np.testing.assert_array_equal(np.array([s[0] for s in seen]), arr["q_sensed"])
    np.testing.assert_array_equal(np.array([s[1] for s in seen]), arr["qd_sensed"])
    np.testing.assert_array_equal(np.array([s[2] for s in seen]), arr["tau_s_sensed"])
    np.testing.assert_array_equal(arr["q_sensed"], step * np.round(arr["q"] / step))
    assert np.abs(arr["q_sensed"] - arr["q"]).max() <= step / 2 + 1e-15
    assert 0.1 < np.std(arr["tau_s_sensed"] - arr["tau_s"]) / 0.3 < 1.5
    # The log's tracking errors are the true ones.
    np.testing.assert_allclose(arr["e"], arr["q_d"] - arr["q"], rtol=0, atol=1e-15)


def test_exact_sensors_add_nothing():
    plain = lwrsim.run("joint", plant="analytic", timing__duration=0.2)
    exact = lwrsim.run("joint", plant="analytic", timing__duration=0.2, sensors__velocity="exact")
    assert "q_sensed" not in exact.arrays
    np.testing.assert_array_equal(plain.arrays["q"], exact.arrays["q"])

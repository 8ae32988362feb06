"""Ekeberg's CPG shows the behaviour of ../shared/notes/ekeberg-cpg.md (time scale 1 in these tests,
so the numbers compare with Ekeberg's directly)."""

import math

import numpy as np
import pytest

from snakecpg.sim.cpg import ADAPT_MU, CPG, GAIN, THRESHOLD, CPGConfig, outputs, window_counts

DT = 0.0005  # s; the reference table was made with 0.5 ms steps


def record(cfg: CPGConfig, left: float, right: float, warm_s: float, rec_s: float, dt: float = DT):
    cpg = CPG(cfg, dt_s=dt)
    cpg.step(left, right, int(warm_s / dt))
    out = np.empty((int(rec_s / dt), cfg.n_segments, 2))
    for i in range(out.shape[0]):
        cpg.step(left, right)
        out[i] = cpg.motoneurons()
    return out


def upward_crossings(x: np.ndarray) -> np.ndarray:
    x = x - x.mean()
    return np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))


def frequency_hz(signal: np.ndarray, dt: float = DT) -> float:
    z = upward_crossings(signal)
    if len(z) < 3:
        return 0.0
    return (len(z) - 1) / ((z[-1] - z[0]) * dt)


SINGLE = CPGConfig(n_segments=1, head_extra_segments=0, time_scale=1.0)


def test_window_normalisation_counts_sources():
    counts = window_counts(100, 5)
    assert counts[0] == 6 and counts[50] == 11 and counts[-1] == 6


@pytest.mark.parametrize(
    "drive, freq_hz, peak",
    [(0.2, 1.65, 0.38), (0.3, 2.72, 0.47), (0.5, 3.63, 0.61), (0.7, 4.31, 0.71), (1.0, 5.46, 0.81)],
)
def test_single_segment_matches_reference_table(drive, freq_hz, peak):
    mn = record(SINGLE, drive, drive, warm_s=2.0, rec_s=3.0)[:, 0, :]
    # Tolerances: 3 % in frequency and 0.02 in peak, the spread between step sizes 0.5-1 ms.
    assert frequency_hz(mn[:, 0] - mn[:, 1]) == pytest.approx(freq_hz, rel=0.03)
    assert mn[:, 0].max() == pytest.approx(peak, abs=0.02)


def test_left_and_right_alternate_in_antiphase():
    for drive in (0.3, 0.5, 0.9):
        mn = record(SINGLE, drive, drive, warm_s=2.0, rec_s=3.0)[:, 0, :]
        left = mn[:, 0] - mn[:, 0].mean()
        right = mn[:, 1] - mn[:, 1].mean()
        # Antiphase: correlation near -1 (in phase would be +1).
        assert np.corrcoef(left, right)[0, 1] < -0.8
        # And half a cycle apart: the lag maximising the cross-correlation is ~T/2.
        period = 1.0 / frequency_hz(mn[:, 0])
        lags = np.arange(int(period / DT))
        xc = [np.dot(left[: -len(lags)], right[lag : lag - len(lags)]) for lag in lags]
        assert lags[int(np.argmax(xc))] * DT == pytest.approx(period / 2, rel=0.1)


def test_frequency_rises_with_drive():
    freqs = []
    for drive in (0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0):
        mn = record(SINGLE, drive, drive, warm_s=2.0, rec_s=3.0)[:, 0, :]
        freqs.append(frequency_hz(mn[:, 0]))
    assert np.all(np.diff(freqs) > 0), freqs


def test_time_scale_divides_frequency():
    base = record(SINGLE, 0.5, 0.5, warm_s=2.0, rec_s=3.0)[:, 0, 0]
    slow = record(
        CPGConfig(n_segments=1, head_extra_segments=0, time_scale=2.0),
        0.5,
        0.5,
        warm_s=4.0,
        rec_s=6.0,
        dt=2 * DT,
    )[:, 0, 0]
    assert frequency_hz(slow, 2 * DT) == pytest.approx(frequency_hz(base) / 2, rel=0.01)


def test_chain_locks_into_head_to_tail_travelling_wave():
    cfg = CPGConfig(time_scale=1.0)  # 100 segments, reach 5, +0.2 drive on segments 1-10
    mn = record(cfg, 0.5, 0.5, warm_s=20.0, rec_s=3.0, dt=0.001)
    diff = mn[:, :, 0] - mn[:, :, 1]
    freqs = [frequency_hz(diff[:, s], 0.001) for s in range(0, 100, 10)]
    # All segments locked to one frequency near the reference 3.66 Hz.
    assert max(freqs) - min(freqs) < 0.05
    assert np.mean(freqs) == pytest.approx(3.66, rel=0.05)
    # Phase lag of segment 10 i relative to segment 1, in cycles, from the upward crossings.
    period = 1.0 / np.mean(freqs)
    t_head = upward_crossings(diff[:, 0])[1] * 0.001
    lags = []
    for seg in range(9, 100, 10):
        crossings = upward_crossings(diff[:, seg]) * 0.001
        lags.append(((crossings[crossings > t_head][0] - t_head) / period) % 1.0)
    # Head to tail: the lag grows along the body (monotonic), reaching most of a cycle at the tail.
    assert np.all(np.diff(lags) > 0), lags
    assert 0.6 < lags[-1] < 1.0


def test_uneven_drive_gives_uneven_output():
    mn = record(SINGLE, 0.6, 0.4, warm_s=2.0, rec_s=3.0)[:, 0, :]
    # Reference: MN_L peak 0.67, MN_R peak 0.55.
    assert mn[:, 0].max() == pytest.approx(0.67, abs=0.03)
    assert mn[:, 1].max() == pytest.approx(0.55, abs=0.03)
    assert mn[:, 0].mean() > mn[:, 1].mean()


def test_below_threshold_drive_does_not_oscillate():
    mn = record(SINGLE, 0.1, 0.1, warm_s=2.0, rec_s=3.0)[:, 0, :]
    assert np.ptp(mn[:, 0] - mn[:, 1]) < 1e-3


def _outputs_by_the_formula(state: np.ndarray) -> np.ndarray:
    """u = max(0, 1 - exp((Theta - xi+) Gamma) - xi- - mu theta) for every neuron, in plain Python
    (math.exp is the C library's exp, the one the compiled kernel calls)."""
    out = np.empty(state.shape[1:])
    for i, s, t in np.ndindex(*out.shape):
        v = 1.0 - math.exp((THRESHOLD[t] - state[0, i, s, t]) * GAIN[t])
        v -= state[1, i, s, t] + ADAPT_MU[t] * state[2, i, s, t]
        out[i, s, t] = v if v > 0.0 else 0.0
    return out


def test_outputs_are_the_formula_bit_for_bit_silent_neurons_included():
    # The kernel skips exp for neurons it can prove silent; every output must still be the formula's.
    cpg = CPG(CPGConfig(), dt_s=0.002)
    cpg.step(0.5, 0.5, 3000)
    silent = skipped = 0
    for k in range(40):
        cpg.step(0.5, 0.5 + 0.2 * math.sin(k), 7)
        kernel = np.empty_like(cpg._u)
        outputs(cpg.state, kernel)
        expected = _outputs_by_the_formula(cpg.state)
        assert (kernel.view(np.int64) == expected.view(np.int64)).all()
        silent += int((expected == 0.0).sum())
        rest = cpg.state[1] + ADAPT_MU * cpg.state[2]
        skipped += int(((rest >= 1.0) | ((cpg.state[0] <= THRESHOLD) & (rest >= 0.0))).sum())
    # The comparison covers both kinds of neuron: many skipped (about 40 %), many computed.
    assert 0.2 < skipped / (40 * cpg.state[0].size) < 0.8 and skipped <= silent

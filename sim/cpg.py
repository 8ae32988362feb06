"""Ekeberg's lamprey central pattern generator (Ekeberg 1993), vectorised and compiled with numba.

A chain of ``n_segments`` segments (paper: 100), segment 0 at the head. Each segment has two sides
(0 = left, 1 = right) with four neuron types each (0 = EIN, 1 = CIN, 2 = LIN, 3 = MN): 8 neurons per
segment. Each neuron has three state variables, xi+ (excitatory input), xi- (inhibitory input) and
theta (adaptation): 100 x 8 x 3 = 2400 numbers, the paper's CPG state.

Neuron dynamics (Ekeberg's units: time in ms, here multiplied by ``time_scale``)::

    tau_D dxi+/dt  = sum_exc w u_pre + w_BS u_BS - xi+
    tau_D dxi-/dt  = sum_inh |w| u_pre - xi-
    tau_A dtheta/dt = u - theta
    u = max(0, 1 - exp((Theta - xi+) Gamma) - xi- - mu theta)

Coupling between segments: every presynaptic type reaches the same target types in the segments
within +-``reach`` (itself included), with the intra-segment weight divided by the number of source
segments that reach the target, so every segment receives the same total input as an isolated one.
The wave travels head to tail because the first ``head_extra_segments`` segments get
``head_extra_drive`` more brainstem drive.

Integration is exponential Euler (x <- x_inf + (x - x_inf) exp(-dt / tau)), exact for the linear
input dynamics with the inputs held over one step and stable for any dt.

State layout: an array of shape ``(3, n_segments, 2, 4)`` holding xi+, xi-, theta.

The compiled functions are cached on disk (numba ``cache=True``, in ``__pycache__``); numba keys a
cache on this file's size and time, not on the module's import name (docs/performance.md#the-numba-cache).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

EIN, CIN, LIN, MN = 0, 1, 2, 3
LEFT, RIGHT = 0, 1
N_TYPES = 4

# Ekeberg's neuron parameters, per type (EIN, CIN, LIN, MN).
THRESHOLD = np.array([-0.2, 0.5, 8.0, 0.1])
"""Theta: threshold of the output function."""
GAIN = np.array([1.8, 1.0, 0.5, 0.3])
"""Gamma: gain of the output function."""
TAU_D_MS = np.array([30.0, 20.0, 50.0, 20.0])
"""tau_D: time constant of the synaptic input (ms, before time scaling)."""
ADAPT_MU = np.array([0.3, 0.3, 0.0, 0.0])
"""mu: strength of adaptation."""
TAU_A_MS = np.array([400.0, 200.0, 1.0, 1.0])
"""tau_A: adaptation time constant (ms). LIN and MN have mu = 0, so theirs is irrelevant."""

# Synapses inside a segment: W_EXC[pre, post] from EIN (same side), W_CIN[pre=CIN, post] to the
# opposite side, W_LIN[post] from LIN (same side). Brainstem weights per target type.
W_FROM_EIN = np.array([0.4, 3.0, 13.0, 1.0])
"""Excitation from EIN to (EIN, CIN, LIN, MN) on the same side."""
W_FROM_CIN = np.array([2.0, 2.0, 1.0, 2.0])
"""Inhibition from CIN to (EIN, CIN, LIN, MN) on the opposite side."""
W_FROM_LIN = np.array([0.0, 1.0, 0.0, 0.0])
"""Inhibition from LIN to (EIN, CIN, LIN, MN) on the same side."""
W_BRAINSTEM = np.array([2.0, 7.0, 5.0, 5.0])
"""Brainstem (tonic) drive weight onto (EIN, CIN, LIN, MN) of the driven side."""


@dataclass(frozen=True)
class CPGConfig:
    """Configuration of the CPG chain. Times in seconds unless the name says otherwise."""

    n_segments: int = 100
    """Segments in the chain (paper: 100)."""
    reach: int = 5
    """Each neuron projects to the segments within +-reach of its own (weights normalised per target)."""
    time_scale: float = 2.0
    """Factor k multiplying every time constant of Ekeberg's network, which divides every frequency by
    k: 2 gives about 1.8 Hz at drive 0.5 (docs/design-choices.md#cpg-time-scale)."""
    head_extra_drive: float = 0.2
    """Extra brainstem drive on the first ``head_extra_segments`` segments; it sets the head-to-tail
    direction of the wave."""
    head_extra_segments: int = 10
    """Number of head segments that get ``head_extra_drive``."""
    warmup_s: float = 12.0
    """CPG-only simulated time at reset (s), so that the chain's phases have locked (>= 5 k s)."""
    warmup_drive: float = 0.5
    """Symmetric drive during warm-up: the policy's mean drive with zero weights (eqs. 11-12)."""

    def __post_init__(self) -> None:
        if self.n_segments < 1:
            raise ValueError(f"n_segments: must be >= 1, got {self.n_segments}")
        if self.reach < 0:
            raise ValueError(f"reach: must be >= 0, got {self.reach}")
        if not (0 < self.time_scale < float("inf")):
            raise ValueError(f"time_scale: must be positive and finite, got {self.time_scale}")
        if not (0 <= self.head_extra_segments <= self.n_segments):
            raise ValueError("head_extra_segments: must be within 0..n_segments")
        if not (self.warmup_s >= 0):
            raise ValueError(f"warmup_s: must be >= 0, got {self.warmup_s}")


def new_state(cfg: CPGConfig) -> np.ndarray:
    """Return a zero CPG state with a slight left/right asymmetry.

    The perfectly symmetric state sits on an unstable synchronous solution; a small extra excitation
    of the left side selects the alternating one deterministically (no randomness needed).
    """
    state = np.zeros((3, cfg.n_segments, 2, N_TYPES))
    state[0, :, LEFT, :] = 0.05
    return state


def window_counts(n_segments: int, reach: int) -> np.ndarray:
    """Number of source segments within +-reach of each target segment (itself included)."""
    idx = np.arange(n_segments)
    return (np.minimum(idx + reach, n_segments - 1) - np.maximum(idx - reach, 0) + 1).astype(float)


@dataclass(frozen=True)
class CPGKernelParams:
    """Precomputed arrays for the compiled step, derived from a ``CPGConfig`` and a step size."""

    decay_d: np.ndarray
    """exp(-dt / (k tau_D)) per type."""
    decay_a: np.ndarray
    """exp(-dt / (k tau_A)) per type."""
    inv_count: np.ndarray
    """1 / window_counts per segment."""
    extra_drive: np.ndarray
    """Additional brainstem drive per segment (head excitation)."""
    reach: int


def kernel_params(cfg: CPGConfig, dt_s: float) -> CPGKernelParams:
    """Precompute the per-step constants for integrating ``cfg`` with step ``dt_s`` seconds."""
    dt_ms = dt_s * 1000.0
    extra = np.zeros(cfg.n_segments)
    extra[: cfg.head_extra_segments] = cfg.head_extra_drive
    return CPGKernelParams(
        decay_d=np.exp(-dt_ms / (cfg.time_scale * TAU_D_MS)),
        decay_a=np.exp(-dt_ms / (cfg.time_scale * TAU_A_MS)),
        inv_count=1.0 / window_counts(cfg.n_segments, cfg.reach),
        extra_drive=extra,
        reach=cfg.reach,
    )


@numba.njit(cache=True, nogil=True, fastmath=False)
def outputs(state: np.ndarray, out: np.ndarray) -> None:
    """Write every neuron's output u (shape (n_segments, 2, 4)) for ``state`` into ``out``.

    A neuron whose output is 0 whatever exp gives is not sent through exp: its inhibition plus
    adaptation r = xi- + mu theta is >= 1 (1 - exp(.) <= 1), or xi+ <= Theta with r >= 0 (then
    exp(.) >= 1). Both tests are exact in floating point, so every output is bit for bit the formula's;
    about 40 % of the neurons are silent at any time (docs/performance.md#the-cpg-kernel-and-what-is-left).
    """
    n = state.shape[1]
    for i in range(n):
        for s in range(2):
            for t in range(4):
                xi_exc = state[0, i, s, t]
                rest = state[1, i, s, t] + ADAPT_MU[t] * state[2, i, s, t]
                if rest >= 1.0 or (xi_exc <= THRESHOLD[t] and rest >= 0.0):
                    out[i, s, t] = 0.0
                else:
                    v = 1.0 - np.exp((THRESHOLD[t] - xi_exc) * GAIN[t])
                    v -= rest
                    out[i, s, t] = v if v > 0.0 else 0.0


@numba.njit(cache=True, nogil=True, fastmath=False)
def step(
    state: np.ndarray,
    u: np.ndarray,
    csum: np.ndarray,
    drive_left: float,
    drive_right: float,
    decay_d: np.ndarray,
    decay_a: np.ndarray,
    inv_count: np.ndarray,
    extra_drive: np.ndarray,
    reach: int,
) -> None:
    """Advance ``state`` in place by one exponential-Euler step.

    ``u`` (n, 2, 4) is scratch for the outputs and holds the outputs of the state *before* the step
    on return; ``csum`` (n + 1, 2, 3) is scratch for the windowed sums of EIN, CIN, LIN outputs.
    """
    n = state.shape[1]
    outputs(state, u)
    # Prefix sums of the presynaptic outputs along the chain, per side and source type.
    for s in range(2):
        for p in range(3):
            csum[0, s, p] = 0.0
    for i in range(n):
        for s in range(2):
            for p in range(3):
                csum[i + 1, s, p] = csum[i, s, p] + u[i, s, p]
    for i in range(n):
        lo = i - reach
        if lo < 0:
            lo = 0
        hi = i + reach + 1
        if hi > n:
            hi = n
        w = inv_count[i]
        for s in range(2):
            o = 1 - s
            ein = (csum[hi, s, EIN] - csum[lo, s, EIN]) * w
            lin = (csum[hi, s, LIN] - csum[lo, s, LIN]) * w
            cin_opp = (csum[hi, o, CIN] - csum[lo, o, CIN]) * w
            drive = (drive_left if s == 0 else drive_right) + extra_drive[i]
            for t in range(4):
                exc = W_FROM_EIN[t] * ein + W_BRAINSTEM[t] * drive
                inh = W_FROM_CIN[t] * cin_opp + W_FROM_LIN[t] * lin
                dd = decay_d[t]
                state[0, i, s, t] = exc + (state[0, i, s, t] - exc) * dd
                state[1, i, s, t] = inh + (state[1, i, s, t] - inh) * dd
                ua = u[i, s, t]
                state[2, i, s, t] = ua + (state[2, i, s, t] - ua) * decay_a[t]


class CPG:
    """A stand-alone CPG chain (used for tests, benchmarks and warm-up; the coupled system calls the
    compiled step directly)."""

    def __init__(self, cfg: CPGConfig, dt_s: float = 0.001) -> None:
        self.cfg = cfg
        self.dt_s = dt_s
        self.params = kernel_params(cfg, dt_s)
        self.state = new_state(cfg)
        self._u = np.zeros((cfg.n_segments, 2, N_TYPES))
        self._csum = np.zeros((cfg.n_segments + 1, 2, 3))

    def step(self, drive_left: float, drive_right: float, n_steps: int = 1) -> None:
        """Advance by ``n_steps`` steps of ``dt_s`` with constant brainstem drives."""
        p = self.params
        for _ in range(n_steps):
            step(
                self.state,
                self._u,
                self._csum,
                drive_left,
                drive_right,
                p.decay_d,
                p.decay_a,
                p.inv_count,
                p.extra_drive,
                p.reach,
            )

    def motoneurons(self) -> np.ndarray:
        """Current MN outputs, shape (n_segments, 2): column 0 left, column 1 right."""
        outputs(self.state, self._u)
        return self._u[:, :, MN].copy()

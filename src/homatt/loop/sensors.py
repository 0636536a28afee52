"""The sensor: measurement noise on the attitude and the body rate (paper Section 4.5, Case 2).

:class:`MeasurementNoise` is the model of ``docs/interpretation.md`` (Case 2 noise): the
measured attitude is ``R~ = Exp(n_R) R`` and the measured rate ``omega~ = omega + n_w``, with
every component of ``n_R`` uniform on ``[-attitude, attitude]`` and of ``n_w`` on ``[-rate,
rate]``, drawn anew at every control instant and held until the next one.

Random numbers
--------------
Each trajectory has its own stream: NumPy's ``PCG64`` seeded with the trajectory's seed, exactly
as ``numpy.random.default_rng(seed).uniform(-1, 1, size=(count, 6))`` would draw it, row ``j``
at control instant ``j``.  The stream is advanced inside the compiled engine (:func:`pcg64_next`
re-implements PCG64's 128-bit LCG step and XSL-RR output), so a noisy batch needs no noise
tables, and the same seed gives the same noise bit for bit in a single run, in a batch, on any
number of threads and in any chunk.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .._checks import nonnegative_integer, real_number
from .._jit import jit
from .parts import DRAW_LAWS, SENSOR_LAWS, Sensor, register_scenario_part
from ..so3 import exp_into, log_into

__all__ = ["MeasurementNoise", "SensorBias", "NoiseSequence", "SequenceRecord", "next_row", "sequence_rows",
           "FeedbackNoise", "FeedbackRecord", "ComputationDelay", "pcg64_state", "pcg64_next", "next_uniform",
           "draw_noise", "draw_direction",
           "measure", "NoiseRecord", "BiasRecord", "DelayRecord"]

_M32 = np.uint64(0xFFFFFFFF)
_MULT_HI = np.uint64(0x2360ED051FC65DA4)  # PCG_DEFAULT_MULTIPLIER_128
_MULT_LO = np.uint64(0x4385DF649FCCF645)
_S32 = np.uint64(32)
_S58 = np.uint64(58)
_S11 = np.uint64(11)
_S63 = np.uint64(63)
_ONE = np.uint64(1)


def _amplitude(value, name: str) -> float:
    v = real_number(value, f"noise amplitude {name}")
    if v < 0.0:
        raise ValueError(f"noise amplitude {name} must be a finite number >= 0, got {v:g}")
    return v


@dataclass(frozen=True)
class MeasurementNoise(Sensor, standard=True):
    """Uniform measurement noise: attitude (rad, per component of n_R) and rate (rad/s); a
    :class:`homatt.loop.parts.Sensor` (record :class:`NoiseRecord`)."""

    attitude: float = 0.05
    rate: float = 0.05

    def __post_init__(self):
        object.__setattr__(self, "attitude", _amplitude(self.attitude, "attitude"))
        object.__setattr__(self, "rate", _amplitude(self.rate, "rate"))

    def draw(self, seed, count: int) -> np.ndarray:
        """The first ``count`` draws ``[n_R, n_w]`` ``(count, 6)`` of the stream of ``seed``
        (what the engine uses at control instants ``0 .. count-1``)."""
        state = pcg64_state(seed)
        out = np.empty((nonnegative_integer(count, "count"), 6))
        _draw_rows(state, np.array([self.attitude, self.rate]), out)
        return out

    def describe(self) -> str:
        """One line saying what the sensor does (for summaries)."""
        return f"attitude {self.attitude:g} rad, rate {self.rate:g} rad/s"

    @classmethod
    def batch_records(cls, acting, seeds):
        """One :class:`NoiseRecord`: at most one MeasurementNoise per trajectory."""
        n = len(acting)
        record = NoiseRecord(np.zeros((n, 2)), np.zeros((n, 6)), np.zeros((n, 4), dtype=np.uint64))
        for i, items in enumerate(acting):
            if len(items) > 1:
                raise ValueError(f"trajectory {i} has {len(items)} MeasurementNoise sensors: at most one "
                                 "(its amplitudes are per component)")
            for s in items:
                record.amplitude[i] = (s.attitude, s.rate)
                if s.attitude > 0 or s.rate > 0:
                    record.stream[i] = pcg64_state(seeds[i])
        return [record]


def pcg64_state(seed, stream: int = 0) -> np.ndarray:
    """``[state_hi, state_lo, inc_hi, inc_lo]`` (uint64) of ``numpy.random.PCG64(seed)``.

    ``stream > 0`` gives an independent stream of the same seed (``SeedSequence([seed, stream])``),
    for randomness other than the measurement noise."""
    if seed is not None:
        seed = nonnegative_integer(seed, "seed")
    if stream and seed is not None:
        seed = np.random.SeedSequence([int(seed), int(stream)])
    st = np.random.PCG64(seed).state["state"]
    mask = (1 << 64) - 1
    s, inc = int(st["state"]), int(st["inc"])
    return np.array([s >> 64, s & mask, inc >> 64, inc & mask], dtype=np.uint64)


@jit(hot=True)
def _mul_64x64(a, b):
    """Full 128-bit product of two uint64: ``(hi, lo)``."""
    a_lo = a & _M32
    a_hi = a >> _S32
    b_lo = b & _M32
    b_hi = b >> _S32
    ll = a_lo * b_lo
    lh = a_lo * b_hi
    hl = a_hi * b_lo
    hh = a_hi * b_hi
    mid = (ll >> _S32) + (lh & _M32) + (hl & _M32)
    lo = (ll & _M32) | (mid << _S32)
    hi = hh + (lh >> _S32) + (hl >> _S32) + (mid >> _S32)
    return hi, lo


@jit(hot=True)
def pcg64_next(state):
    """Advance ``state`` ``[s_hi, s_lo, inc_hi, inc_lo]`` one step and return the next uint64.

    PCG64 (O'Neill 2014) as in NumPy: ``s <- s * M + inc (mod 2^128)``, output
    ``rotr64(s_hi ^ s_lo, s_hi >> 58)`` of the new state."""
    hi, lo = state[0], state[1]
    p_hi, p_lo = _mul_64x64(lo, _MULT_LO)
    p_hi = p_hi + lo * _MULT_HI + hi * _MULT_LO
    new_lo = p_lo + state[3]
    carry = _ONE if new_lo < p_lo else np.uint64(0)
    new_hi = p_hi + state[2] + carry
    state[0] = new_hi
    state[1] = new_lo
    x = new_hi ^ new_lo
    r = new_hi >> _S58
    return (x >> r) | (x << ((_S63 + _ONE - r) & _S63))


@jit(hot=True)
def next_uniform(state):
    """Next double in ``[0, 1)``: NumPy's ``(next_uint64 >> 11) * 2^-53``."""
    return float(pcg64_next(state) >> _S11) * (1.0 / 9007199254740992.0)


@jit(hot=True)
def draw_noise(state, attitude, rate, out):
    """``out (6,) <- [n_R, n_w]``: six draws of ``uniform(-1, 1)`` scaled by the amplitudes."""
    for a in range(6):
        v = -1.0 + 2.0 * next_uniform(state)
        out[a] = v * (attitude if a < 3 else rate)


@jit(hot=True)
def draw_direction(state, amplitude, out):
    """``out (3,) <-`` a vector of norm ``amplitude``, direction uniform on the sphere
    (Archimedes: ``z`` uniform on [-1, 1], azimuth uniform)."""
    z = -1.0 + 2.0 * next_uniform(state)
    phi = 2.0 * math.pi * next_uniform(state)
    rho = math.sqrt(max(0.0, 1.0 - z * z))
    out[0] = amplitude * rho * math.cos(phi)
    out[1] = amplitude * rho * math.sin(phi)
    out[2] = amplitude * z


@jit(hot=True)
def measure(noise, R, w, E):
    """``R <- Exp(n_R) R``, ``w <- w + n_w`` in place, for the held draw ``noise (6,)`` (E: 3x3
    scratch)."""
    exp_into(noise[0:3], E)
    for a in range(3):
        w[a] += noise[3 + a]
    for b in range(3):
        r0, r1, r2 = R[0, b], R[1, b], R[2, b]
        for a in range(3):
            R[a, b] = E[a, 0] * r0 + E[a, 1] * r1 + E[a, 2] * r2


@jit
def _draw_rows(state, amplitude, out):
    for j in range(out.shape[0]):
        draw_noise(state, amplitude[0], amplitude[1], out[j])


class NoiseRecord(NamedTuple):
    """Rows of :class:`MeasurementNoise`: amplitudes, the held draw and its random stream."""

    amplitude: np.ndarray  # (N, 2): attitude (rad), rate (rad/s); zero: not measured with noise
    held: np.ndarray  # (N, 6): [n_R, n_w] of the current control period
    stream: np.ndarray  # (N, 4) uint64: PCG64 of the trajectory's seed


@DRAW_LAWS.register(NoiseRecord)
@jit(hot=True)
def _noise_draw(p, i):
    if p.amplitude[i, 0] > 0.0 or p.amplitude[i, 1] > 0.0:
        draw_noise(p.stream[i], p.amplitude[i, 0], p.amplitude[i, 1], p.held[i])
    return None


@SENSOR_LAWS.register(NoiseRecord)
@jit(hot=True)
def _noise_law(p, i, R, w, E):
    if p.amplitude[i, 0] > 0.0 or p.amplitude[i, 1] > 0.0:
        measure(p.held[i], R, w, E)
        return True
    return False


# ---------------------------------------------------------------------------------------------
# worst-sign noise and the computation delay (the real loop's checks, docs/real-loop.md)


def _vector3(value, name: str) -> np.ndarray:
    v = np.array(value, dtype=np.float64).reshape(-1)
    if v.shape != (3,) or not np.isfinite(v).all():
        raise ValueError(f"{name} must be 3 finite numbers, got {value!r}")
    return v


@dataclass(frozen=True)
class SensorBias(Sensor, standard=True):
    """A measurement error of fixed size: ``R~ = Exp(b_R) R``, ``omega~ = omega + b_w`` with the
    given vectors (rad, rad/s), held for the whole run or, with ``alternate``, of alternating sign
    from one control period to the next (``+b`` in period 0).  The corners of a noise box
    ``|n_i| <= a`` with constant or alternating sign are the worst cases of bounded noise that a
    uniform draw almost never produces (a constant one shifts the equilibrium by the full bound;
    an alternating one excites the sampled loop's period-2 mode)."""

    attitude: object = (0.0, 0.0, 0.0)
    rate: object = (0.0, 0.0, 0.0)
    alternate: bool = False

    def __post_init__(self):
        object.__setattr__(self, "attitude", _vector3(self.attitude, "SensorBias.attitude"))
        object.__setattr__(self, "rate", _vector3(self.rate, "SensorBias.rate"))
        object.__setattr__(self, "alternate", bool(self.alternate))

    def describe(self) -> str:
        """One line saying what the sensor does (for summaries)."""
        kind = "alternating" if self.alternate else "constant"
        return f"{kind} bias attitude {self.attitude.tolist()} rad, rate {self.rate.tolist()} rad/s"

    @classmethod
    def batch_records(cls, acting, seeds):
        """One :class:`BiasRecord`: at most one SensorBias per trajectory."""
        n = len(acting)
        record = BiasRecord(np.zeros((n, 6)), np.zeros((n, 2)))
        for i, items in enumerate(acting):
            if len(items) > 1:
                raise ValueError(f"trajectory {i} has {len(items)} SensorBias sensors: at most one")
            for s in items:
                record.held[i, :3], record.held[i, 3:] = s.attitude, s.rate
                record.mode[i] = (1.0, 1.0 if s.alternate else 0.0)
        return [record]


class BiasRecord(NamedTuple):
    """Rows of :class:`SensorBias`: the error of the current period ``[b_R, b_w]`` and
    ``[active, alternating]``; the draw law flips ``held`` at every control instant but the first."""

    held: np.ndarray  # (N, 6)
    mode: np.ndarray  # (N, 2): active (1/0), alternating (1/0 before the first instant, 2 after)


@DRAW_LAWS.register(BiasRecord)
@jit(hot=True)
def _bias_draw(p, i):
    m = p.mode[i]
    if m[1] == 2.0:
        for a in range(6):
            p.held[i, a] = -p.held[i, a]
    elif m[1] == 1.0:
        m[1] = 2.0  # period 0 keeps +b
    return None


@SENSOR_LAWS.register(BiasRecord)
@jit(hot=True)
def _bias_law(p, i, R, w, E):
    if p.mode[i, 0] == 0.0:
        return False
    measure(p.held[i], R, w, E)
    return True


def _table(value, name: str) -> np.ndarray:
    t = np.array(value, dtype=np.float64)
    if t.ndim == 1 and t.shape == (3,):
        t = t[None, :]
    if t.ndim != 2 or t.shape[1] != 3 or t.shape[0] == 0 or not np.isfinite(t).all():
        raise ValueError(f"{name} must be a (K, 3) table of finite numbers (one row per control period), got "
                         f"shape {t.shape}")
    return t


@dataclass(frozen=True)
class NoiseSequence(Sensor, standard=True):
    """A measurement error given control period by control period: in period ``k`` the measured
    attitude is ``R~ = Exp(n_R[k]) R`` and the rate ``omega~ = omega + n_w[k]``, with ``attitude``
    and ``rate`` ``(K, 3)`` tables (rad, rad/s; one of them may be a single row, repeated).  After
    the last row the table starts again (``cyclic``) or its last row is held.  Any bounded noise
    sequence is one of these: the falsifier (:mod:`homatt.studies.falsify`) writes square waves,
    sinusoids, switched corners and the time-reversed impulse response of the loop as tables."""

    attitude: object = ((0.0, 0.0, 0.0),)
    rate: object = ((0.0, 0.0, 0.0),)
    cyclic: bool = False

    def __post_init__(self):
        a = _table(self.attitude, "NoiseSequence.attitude")
        b = _table(self.rate, "NoiseSequence.rate")
        if len(a) != len(b):
            if len(a) == 1:
                a = np.repeat(a, len(b), axis=0)
            elif len(b) == 1:
                b = np.repeat(b, len(a), axis=0)
            else:
                raise ValueError(f"NoiseSequence.attitude has {len(a)} rows and rate {len(b)}: give the same number "
                                 "(or one row for a constant)")
        a.setflags(write=False)
        b.setflags(write=False)
        object.__setattr__(self, "attitude", a)
        object.__setattr__(self, "rate", b)
        object.__setattr__(self, "cyclic", bool(self.cyclic))

    @property
    def bounds(self) -> tuple[float, float]:
        """``(max |n_R_i|, max |n_w_i|)`` over the table: the noise box it stays in."""
        return float(np.abs(self.attitude).max()), float(np.abs(self.rate).max())

    def describe(self) -> str:
        """One line saying what the sensor does (for summaries)."""
        a, b = self.bounds
        return (f"noise sequence of {len(self.attitude)} periods ({'cyclic' if self.cyclic else 'last row held'}), "
                f"|n_R_i| <= {a:g} rad, |n_w_i| <= {b:g} rad/s")

    @classmethod
    def batch_records(cls, acting, seeds):
        """One :class:`SequenceRecord` (its table as long as the longest row's)."""
        table, state = sequence_rows(acting, "NoiseSequence sensors", lambda s: np.hstack([s.attitude, s.rate]), 6)
        return [SequenceRecord(table, state)]


def sequence_rows(acting, what: str, table_of, width: int, extra_of=lambda part: ()) -> tuple:
    """The ``(table (N, K, width), state (N, 4 + extra))`` of a part given period by period:
    ``table_of(part)`` its ``(m, width)`` rows, ``extra_of(part)`` its state columns after
    ``[active, rows, current row (-1 before the first instant), cyclic]`` (the same number for
    every part of a class); at most one per row."""
    n = len(acting)
    parts = [items[0] if items else None for items in acting]
    for i, items in enumerate(acting):
        if len(items) > 1:
            raise ValueError(f"trajectory {i} has {len(items)} {what}: at most one")
    tables = [None if p is None else table_of(p) for p in parts]
    k = max([len(t) for t in tables if t is not None] + [1])
    n_extra = len(extra_of(None))
    table, state = np.zeros((n, k, width)), np.zeros((n, 4 + n_extra))
    for i, (p, t) in enumerate(zip(parts, tables)):
        if p is not None:
            table[i, :len(t)] = t
            state[i] = (1.0, len(t), -1.0, 1.0 if p.cyclic else 0.0) + tuple(extra_of(p))
    return table, state


class SequenceRecord(NamedTuple):
    """Rows of :class:`NoiseSequence` (and of :class:`~homatt.loop.disturbances.TorqueSequence`):
    the table and ``[active, rows, current row, cyclic]``; the draw law moves to the next row at
    every control instant (row 0 at instant 0)."""

    table: np.ndarray  # (N, K, 6)
    state: np.ndarray  # (N, 4)


@jit(hot=True)
def next_row(state):
    """Advance a sequence's ``[active, rows, current, cyclic]`` to the next control period's row."""
    k = state[2] + 1.0
    if k >= state[1]:
        k = k - state[1] if state[3] != 0.0 else state[1] - 1.0
    state[2] = k


@DRAW_LAWS.register(SequenceRecord)
@jit(hot=True)
def _sequence_draw(p, i):
    if p.state[i, 0] != 0.0:
        next_row(p.state[i])
    return None


@SENSOR_LAWS.register(SequenceRecord)
@jit(hot=True)
def _sequence_law(p, i, R, w, E):
    if p.state[i, 0] == 0.0:
        return False
    measure(p.table[i, int(p.state[i, 2])], R, w, E)
    return True


@dataclass(frozen=True)
class FeedbackNoise(Sensor, standard=True):
    """A measurement error that depends on the state, for a pointing loop (``R_d = I``, so
    ``theta_e = Log(R)`` and ``omega_e = omega``): at each control instant component ``i`` of the
    attitude error is ``attitude[i] * sign(cos(phi_a) theta_i + sin(phi_a) T_a omega_i + beta_a
    a + A_a a sin(2 pi k / P + psi_a))`` and of the rate error ``rate[i] * sign(cos(phi_b) theta_i +
    sin(phi_b) T_b omega_i + beta_b a + A_b a sin(2 pi k / P + psi_b))`` (``a = max |attitude|``,
    ``k`` the control instant; sign(0) = +1), with ``gains = (phi_a, T_a, beta_a, phi_b, T_b,
    beta_b)`` and ``dither = (A_a, A_b, P, psi_a, psi_b)`` (P in control periods; zeros: none) --
    the worst-sign noise of the falsifier's ``feedback`` family (the sign of the error, of its
    rate or of a mix, with a bias and a dither, chosen each period), which no fixed sequence
    reproduces."""

    attitude: object = (0.0, 0.0, 0.0)
    rate: object = (0.0, 0.0, 0.0)
    gains: object = (0.0, 1.0, 0.0, 0.0, 1.0, 0.0)
    dither: object = (0.0, 0.0, 1.0, 0.0, 0.0)

    def __post_init__(self):
        object.__setattr__(self, "attitude", _vector3(self.attitude, "FeedbackNoise.attitude"))
        object.__setattr__(self, "rate", _vector3(self.rate, "FeedbackNoise.rate"))
        g = np.array(self.gains, dtype=np.float64).reshape(-1)
        if g.shape != (6,) or not np.isfinite(g).all():
            raise ValueError(f"FeedbackNoise.gains must be 6 finite numbers (phi_a, T_a, beta_a, phi_b, T_b, beta_b), "
                             f"got {self.gains!r}")
        object.__setattr__(self, "gains", g)
        d = np.array(self.dither, dtype=np.float64).reshape(-1)
        if d.shape != (5,) or not np.isfinite(d).all() or not d[2] > 0:
            raise ValueError(f"FeedbackNoise.dither must be 5 finite numbers (A_a, A_b, P > 0, psi_a, psi_b), got "
                             f"{self.dither!r}")
        object.__setattr__(self, "dither", d)

    @property
    def bounds(self) -> tuple[float, float]:
        """``(max |n_R_i|, max |n_w_i|)``: the noise box it stays in."""
        return float(np.abs(self.attitude).max()), float(np.abs(self.rate).max())

    def describe(self) -> str:
        """One line saying what the sensor does (for summaries)."""
        a, b = self.bounds
        return f"state-dependent worst-sign noise, |n_R_i| <= {a:g} rad, |n_w_i| <= {b:g} rad/s"

    @classmethod
    def batch_records(cls, acting, seeds):
        """One :class:`FeedbackRecord`: at most one FeedbackNoise per trajectory."""
        n = len(acting)
        record = FeedbackRecord(np.zeros((n, 6)), np.zeros((n, 6)), np.zeros((n, 6)), np.zeros(n),
                                np.tile([0.0, 0.0, 1.0, 0.0, 0.0], (n, 1)), np.full(n, -1.0))
        for i, items in enumerate(acting):
            if len(items) > 1:
                raise ValueError(f"trajectory {i} has {len(items)} FeedbackNoise sensors: at most one")
            for s in items:
                record.amplitude[i, :3], record.amplitude[i, 3:] = s.attitude, s.rate
                record.gains[i] = s.gains
                record.dither[i] = s.dither
                record.active[i] = 1.0
        return [record]


class FeedbackRecord(NamedTuple):
    """Rows of :class:`FeedbackNoise`: signed amplitudes, gains, scratch for the error, active,
    the dither and the control instant (advanced by the draw law)."""

    amplitude: np.ndarray  # (N, 6)
    gains: np.ndarray  # (N, 6)
    work: np.ndarray  # (N, 6): theta_e, then the error applied
    active: np.ndarray  # (N,)
    dither: np.ndarray  # (N, 5)
    clock: np.ndarray  # (N,): the control instant, -1 before the first


@DRAW_LAWS.register(FeedbackRecord)
@jit(hot=True)
def _feedback_draw(p, i):
    if p.active[i] != 0.0:
        p.clock[i] += 1.0
    return None


@SENSOR_LAWS.register(FeedbackRecord)
@jit(hot=True)
def _feedback_law(p, i, R, w, E):
    if p.active[i] == 0.0:
        return False
    n = p.work[i]
    g = p.gains[i]
    amp = p.amplitude[i]
    a = max(abs(amp[0]), abs(amp[1]), abs(amp[2]))
    log_into(R, n[0:3])
    ca, sa, cb, sb = math.cos(g[0]), math.sin(g[0]) * g[1], math.cos(g[3]), math.sin(g[3]) * g[4]
    d = p.dither[i]
    phase = 2.0 * math.pi * p.clock[i] / d[2]
    da = (g[2] + d[0] * math.sin(phase + d[3])) * a
    db = (g[5] + d[1] * math.sin(phase + d[4])) * a
    for k in range(3):
        th, om = n[k], w[k]
        sa_k = 1.0 if ca * th + sa * om + da >= 0.0 else -1.0
        sb_k = 1.0 if cb * th + sb * om + db >= 0.0 else -1.0
        n[k] = amp[k] * sa_k
        n[3 + k] = amp[3 + k] * sb_k
    measure(n, R, w, E)
    return True


@dataclass(frozen=True)
class ComputationDelay(Sensor, standard=True):
    """One control period of delay: the tracker at control instant ``k`` sees the measurement of
    instant ``k - 1`` (with the noise drawn then); at instant 0 it sees the current one.  With a
    constant reference this is exactly a torque computed at ``t_{k-1}`` and applied from ``t_k``
    (a flight computer that sends the torque at the next tick); with a moving reference the
    reference is taken at ``t_k``.  It acts last among homatt's sensors, so noise and bias are
    delayed with the state they were measured on."""

    periods: int = 1

    def __post_init__(self):
        if isinstance(self.periods, bool) or self.periods != 1:
            raise ValueError(f"ComputationDelay.periods must be 1 (one control period), got {self.periods!r}")

    def describe(self) -> str:
        """One line saying what the sensor does (for summaries)."""
        return "one control period of delay"

    @classmethod
    def batch_records(cls, acting, seeds):
        """One :class:`DelayRecord`."""
        n = len(acting)
        return [DelayRecord(np.zeros((n, 12)), np.array([-1.0 if items else 0.0 for items in acting]))]


class DelayRecord(NamedTuple):
    """Rows of :class:`ComputationDelay`: the previous measurement ``[R row-major, omega]`` and
    the row's phase (0 inactive, -1 before the first instant, 1 after)."""

    previous: np.ndarray  # (N, 12)
    phase: np.ndarray  # (N,)


@SENSOR_LAWS.register(DelayRecord)
@jit(hot=True)
def _delay_law(p, i, R, w, E):
    ph = p.phase[i]
    if ph == 0.0:
        return False
    prev = p.previous[i]
    # swap the current measurement with the held one, entry by entry (no scratch needed)
    for a in range(3):
        for b in range(3):
            v = R[a, b]
            if ph > 0.0:
                R[a, b] = prev[3 * a + b]
            prev[3 * a + b] = v
        v = w[a]
        if ph > 0.0:
            w[a] = prev[9 + a]
        prev[9 + a] = v
    p.phase[i] = 1.0
    return ph > 0.0


def _noise_of(values: dict):
    """``[noise] attitude, rate`` (bounds of the uniform noise, rad and rad/s; interpretation item 9)."""
    na, nr = (real_number(values.get(k, 0.0), f"noise.{k}", text=True) for k in ("attitude", "rate"))
    if na < 0 or nr < 0:
        raise ValueError("noise.attitude / noise.rate: amplitudes must be >= 0")
    return MeasurementNoise(na, nr) if (na > 0 or nr > 0) else None


register_scenario_part("noise", ("attitude", "rate"), _noise_of, slot="noise", warmup={"attitude": 0.05, "rate": 0.05})

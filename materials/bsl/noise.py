"""BSL's noise (bsl-reference.md section 8): BOOGA's tables, value noise, DNoise3, chaos and bump.

The tables are built once at import, exactly as BOOGA builds them before reading a scene. Every
function exists twice, a numpy reference (float64, vectorised over (..., 3) arrays) and a drjit
version for a JIT array namespace (``drjit.llvm.ad``, ``drjit.cuda.ad``); both run the same code
(``_noise_sums``) so that they perform the same IEEE double operations in the same order and agree
bit for bit with each other and with BOOGA.

drjit is imported only inside the drjit functions: the backend has to be chosen (and libLLVM
pinned) before drjit is first imported, see renderfarm.scene.backend.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = [
    "CHAOS_SCALE",
    "CRC16_TABLE",
    "PERMUTATION",
    "RAND_AFTER_TABLES",
    "VALUES",
    "Drand48",
    "bump_dr",
    "bump_np",
    "chaos_dr",
    "chaos_np",
    "chaos_octaves",
    "crc16",
    "dnoise3_dr",
    "dnoise3_np",
    "drand48_after_tables",
    "noise_dr",
    "noise_np",
]

PERMUTATION_SEED = 123874
TABLE_SIZE = 4096
_MASK = TABLE_SIZE - 1
VALUE_COUNT = 267  # 256 + 11: DNoise3 reads R[m + 8] for m up to 255
LATTICE_OFFSET = 1000000.0  # makes coordinates positive so that trunc acts as floor (P > -1e6)


class Drand48:
    """POSIX ``drand48``: a 48-bit linear congruential generator, the stream BOOGA's tables and
    BSL's ``rand()`` draw from."""

    _A = 0x5DEECE66D
    _C = 0xB
    _MODULUS_MASK = (1 << 48) - 1

    def __init__(self, seed: int = 0) -> None:
        """A generator in the state ``srand48(seed)`` leaves."""
        self._x = 0
        self.seed(seed)

    def seed(self, s: int) -> None:
        """``srand48(s)``: the high 32 bits of the state are s's low 32 bits, the low 16 are 0x330E."""
        self._x = ((s % (1 << 32)) << 16) | 0x330E

    def next(self) -> float:
        """The next value in [0, 1); X / 2**48 is exact in double."""
        self._x = (self._A * self._x + self._C) & self._MODULUS_MASK
        return self._x / (1 << 48)


def _build_permutation(rng: Drand48) -> np.ndarray:
    table = list(range(TABLE_SIZE))
    for i in range(TABLE_SIZE - 1, 0, -1):
        # j ranges over the whole table, not 0..i: a biased shuffle, but it is the original's.
        j = int(rng.next() * TABLE_SIZE)
        table[i], table[j] = table[j], table[i]
    return np.array(table, dtype=np.int32)


def _build_crc_table() -> np.ndarray:
    table = []
    for n in range(256):
        c = n
        for _ in range(8):
            c = (c >> 1) ^ 0xA001 if c & 1 else c >> 1
        table.append(c)
    return np.array(table, dtype=np.uint16)


def _read_only(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


CRC16_TABLE = _read_only(_build_crc_table())
_CRC = [int(c) for c in CRC16_TABLE]  # Python ints: crc16 runs on plain bytes, numpy scalars only slow it down


def crc16(data: bytes) -> int:
    """CRC-16/ARC of ``data`` (BOOGA's hash for the value table)."""
    c = 0
    for b in data:
        c = (c >> 8) ^ _CRC[(c ^ b) & 0xFF]
    return c


def _build_values() -> np.ndarray:
    values = []
    for i in range(VALUE_COUNT):
        v = i * 0.12345
        # BOOGA hashes the doubles' memory: the x86 (little-endian) bytes give the Linux build's table.
        values.append(crc16(struct.pack("<3d", v, v, v)) * (2.0 / 65536.0) - 1.0)
    return np.array(values, dtype=np.float64)


_TABLE_RNG = Drand48(PERMUTATION_SEED)
PERMUTATION = _read_only(_build_permutation(_TABLE_RNG))
VALUES = _read_only(_build_values())
_STATE_AFTER_TABLES = _TABLE_RNG._x


def drand48_after_tables() -> Drand48:
    """A fresh generator in the state BOOGA's stream has once the tables are built: BSL's ``rand()``
    continues from there (section 6.6)."""
    rng = Drand48()
    rng._x = _STATE_AFTER_TABLES
    return rng


_after = drand48_after_tables()
RAND_AFTER_TABLES: tuple[float, ...] = tuple(_after.next() for _ in range(5))
del _after, _TABLE_RNG

# chaos's normalisation p[k]; 1.969 and 1.984 (not 1.96875, 1.984375) are BOOGA's own roundings.
CHAOS_SCALE: tuple[float, ...] = (0.0, 2.0 - 0.01, 2.0 / 1.5 - 0.01, 2.0 / 1.75 - 0.01, 2.0 / 1.875 - 0.01,
                                  2.0 / 1.9375 - 0.01, 2.0 / 1.969 - 0.01, 2.0 / 1.984 - 0.01) + (1.0,) * 14

# Corner orders, (x, y, z) with 0 = the lower lattice point, 1 = the upper. BOOGA sums in these orders
# and floating-point addition is not associative, so they are part of the result.
_NOISE_CORNERS = ((0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0), (0, 0, 1), (1, 0, 1), (0, 1, 1), (1, 1, 1))
_DNOISE_CORNERS = ((0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 1, 1), (1, 1, 1), (1, 0, 1), (0, 0, 1))


class _Ops:
    """What the shared noise code needs from an array library: float -> int truncation, int ->
    float, and the two table look-ups."""

    trunc: Callable[[Any], Any]
    to_float: Callable[[Any], Any]
    perm: Callable[[Any], Any]
    corner_value: Callable[[Any, int], Any]  # R[(H[i] & 255) + offset]: the last hash level and the value at once


class _NumpyOps(_Ops):
    def __init__(self) -> None:
        self.trunc = lambda x: np.asarray(x).astype(np.int64)  # astype truncates towards zero, as C does
        self.to_float = lambda i: np.asarray(i).astype(np.float64)
        self.perm = lambda i: PERMUTATION[i]
        self.corner_value = lambda i, offset: _corner_values(offset)[i]


_NUMPY = _NumpyOps()


class _DrjitOps(_Ops):
    def __init__(self, m: Any) -> None:
        import drjit as dr

        perm = m.Int(PERMUTATION)
        tables = {offset: m.Float64(_corner_values(offset)) for offset in (0, 4, 8)}
        self.trunc = m.Int  # Float64 -> Int32 conversion truncates, like C's (int)
        self.to_float = m.Float64
        # Indices are non-negative (masked), so the Int -> UInt cast only changes the type gather wants.
        self.perm = lambda i: dr.gather(m.Int, perm, m.UInt(i))
        self.corner_value = lambda i, offset: dr.gather(m.Float64, tables[offset], m.UInt(i))


_DRJIT: dict[Any, _DrjitOps] = {}
_CORNER_VALUES: dict[int, np.ndarray] = {}


def _corner_values(offset: int) -> np.ndarray:
    """R[(H[i] & 255) + offset] for every i: a corner's last hash level and its value in one
    look-up (the same numbers; a third fewer gathers per noise, which is most of its cost)."""
    table = _CORNER_VALUES.get(offset)
    if table is None:
        table = _CORNER_VALUES[offset] = _read_only(VALUES[(PERMUTATION & 255) + offset])
    return table


def _drjit_ops(m: Any) -> _DrjitOps:
    ops = _DRJIT.get(m)
    if ops is None:
        ops = _DRJIT[m] = _DrjitOps(m)
    return ops


def _noise_sums(ops: _Ops, p: Sequence[Any], corners: Sequence[tuple[int, int, int]],
                offsets: Sequence[int]) -> list[Any]:
    """BOOGA's lattice sums, Σ w·R[m + offset] over ``corners`` in order, one per offset."""
    lattice = []
    weights = []
    for c in p:
        x = c + LATTICE_OFFSET
        i = ops.trunc(x)
        f = x - ops.to_float(i)
        s = (f * f) * (3.0 - 2.0 * f)
        lattice.append((i & _MASK, (i + 1) & _MASK))
        weights.append((1.0 - s, s))
    (lx, ly, lz), (wx, wy, wz) = lattice, weights
    # The first two hash levels are shared by several corners; looking them up once changes no value.
    hx = [ops.perm(a) for a in lx]
    hxy = {(a, b): ops.perm(hx[a] ^ ly[b]) for a in (0, 1) for b in (0, 1)}
    sums: list[Any] = [None] * len(offsets)
    for a, b, c in corners:
        index = hxy[a, b] ^ lz[c]
        w = (wx[a] * wy[b]) * wz[c]
        for k, offset in enumerate(offsets):
            term = w * ops.corner_value(index, offset)
            sums[k] = term if sums[k] is None else sums[k] + term
    return sums


def _components(p: Any) -> tuple[Any, Any, Any]:
    p = np.asarray(p, dtype=np.float64)
    if p.shape[-1:] != (3,):
        raise ValueError(f"noise needs points of shape (..., 3), not {p.shape}")
    return p[..., 0], p[..., 1], p[..., 2]


def chaos_octaves(n: float) -> int:
    """k = trunc(n), the number of noise octaves of ``chaos(P, n)``; BOOGA's table p[k] ends at 21
    (k > 21 reads past it) and k < 0 never terminates there, so both are errors here."""
    try:
        k = math.trunc(n)
    except (ValueError, OverflowError):
        raise ValueError(f"chaos: the octave count must be a finite number, not {n!r}") from None
    if not 0 <= k < len(CHAOS_SCALE):
        raise ValueError(f"chaos: trunc(n) = {k} octaves is outside 0..{len(CHAOS_SCALE) - 1} "
                         "(BOOGA reads past its table for k > 21 and never terminates for k < 0)")
    return k


def _chaos(noise: Callable[[Any], Any], p: Any, k: int, zero: Any) -> Any:
    # t starts as an array (not 0.0) so that k = 0 still gives one value per point; 0 + x is exact.
    s, t, q = 1.0, zero, p
    for _ in range(k):
        t = t + noise(q) * s
        s = s * 0.5
        q = 2.0 * q
    return (CHAOS_SCALE[k] * t) / 2.0


# numpy reference ---------------------------------------------------------------------------------------------


def noise_np(p: Any) -> np.ndarray:
    """BSL ``noise(P)`` (section 8.2), value noise in [0, 1), for points of shape (..., 3); the result
    has shape (...). Correct for coordinates > -1e6, as BOOGA's."""
    (total,) = _noise_sums(_NUMPY, _components(p), _NOISE_CORNERS, (0,))
    return total / 2.0 + 0.5


def dnoise3_np(p: Any) -> np.ndarray:
    """BOOGA's vector noise ``DNoise3(P)`` (section 8.3), each component in [0, 1); shape (..., 3)."""
    sums = _noise_sums(_NUMPY, _components(p), _DNOISE_CORNERS, (0, 4, 8))
    return np.stack([s / 2.0 + 0.5 for s in sums], axis=-1)


def chaos_np(p: Any, n: float) -> np.ndarray:
    """BSL ``chaos(P, n)`` (section 8.4): trunc(n) octaves of noise, scaled by p[k]; shape (...).
    Raises ValueError unless 0 <= trunc(n) <= 21."""
    p = np.asarray(p, dtype=np.float64)
    return _chaos(noise_np, p, chaos_octaves(n), np.zeros(_components(p)[0].shape))


def bump_np(f1: Any, f2: Any, tpos: Any) -> np.ndarray:
    """BSL ``bump(f1, f2)`` at texture positions ``tpos`` (..., 3): f1·(2·DNoise3(f2·TPos) − 1) per
    component (section 9.5). f1 and f2 are numbers or arrays of shape (...)."""
    f1 = np.asarray(f1, dtype=np.float64)[..., None]
    f2 = np.asarray(f2, dtype=np.float64)[..., None]
    return f1 * (2.0 * dnoise3_np(f2 * np.asarray(tpos, dtype=np.float64)) - 1.0)


# drjit -------------------------------------------------------------------------------------------------------


def noise_dr(m: Any, p: Any) -> Any:
    """``noise_np`` in drjit: ``m`` is an array namespace (``drjit.llvm.ad``), ``p`` an ``m.Array3f64``;
    returns ``m.Float64``."""
    (total,) = _noise_sums(_drjit_ops(m), (p.x, p.y, p.z), _NOISE_CORNERS, (0,))
    return total / 2.0 + 0.5


def dnoise3_dr(m: Any, p: Any) -> Any:
    """``dnoise3_np`` in drjit; returns ``m.Array3f64``."""
    sums = _noise_sums(_drjit_ops(m), (p.x, p.y, p.z), _DNOISE_CORNERS, (0, 4, 8))
    return m.Array3f64(*(s / 2.0 + 0.5 for s in sums))


def chaos_dr(m: Any, p: Any, k: int) -> Any:
    """``chaos_np`` in drjit with the octave count ``k`` fixed when the kernel is traced (the loop is
    unrolled); returns ``m.Float64``. Raises ValueError unless 0 <= trunc(k) <= 21."""
    import drjit as dr

    p = m.Array3f64(p)
    return _chaos(lambda q: noise_dr(m, q), p, chaos_octaves(k), dr.zeros(m.Float64, dr.width(p)))


def bump_dr(m: Any, f1: Any, f2: Any, tpos: Any) -> Any:
    """``bump_np`` in drjit: ``f1``, ``f2`` Python floats or ``m.Float64``, ``tpos`` an ``m.Array3f64``;
    returns ``m.Array3f64``."""
    return f1 * (2.0 * dnoise3_dr(m, f2 * m.Array3f64(tpos)) - 1.0)

"""BSL's noise against the check values of bsl-reference.md (sections 6.6, 8.1, 13.1), and the drjit
versions against the numpy reference, bit for bit."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from materials.bsl import noise as N

P0, PH, P1 = (0.0, 0.0, 0.0), (0.5, 0.5, 0.5), (1.3, -2.7, 0.25)
NOISE_AT = {P0: 0.74066162109375, PH: 0.614776611328125, P1: 0.50095996992333303}
DNOISE_HALF = (0.614776611328125, 0.36246681213378906, 0.57111549377441406)
CHAOS_HALF = (0.61170272827148442, 0.57327415466308596, 0.51530298233032223, 0.52651138305664058,
              0.52863679655136597, 0.52795288850717459, 0.52854548523502964, 0.53192681074142456)
CHAOS_P1_6 = 0.53737551921535742


# 8.1 tables ---------------------------------------------------------------------------------------------------


def test_drand48_first_draw_after_seeding() -> None:
    assert N.Drand48(123874).next() == 0.9360116772159053


def test_drand48_seed_restarts_the_stream() -> None:
    rng = N.Drand48(5)
    first = [rng.next() for _ in range(3)]
    rng.seed(5)
    assert [rng.next() for _ in range(3)] == first


def test_permutation_check_values() -> None:
    h = N.PERMUTATION
    assert h.shape == (4096,) and h.dtype == np.int32
    assert h[:16].tolist() == [0, 699, 921, 2581, 56, 2131, 1433, 2737, 3329, 4057, 818, 8, 2477, 3356, 1546, 3486]
    assert h[4080:].tolist() == [3288, 3188, 2414, 2532, 728, 1554, 1253, 3903, 180, 1218, 2222, 479, 3253, 3316,
                                 2755, 3833]
    assert int(np.dot(np.arange(4096, dtype=np.int64), h.astype(np.int64))) == 17514523306
    assert sorted(h.tolist()) == list(range(4096))


def test_rand_after_tables() -> None:
    assert N.RAND_AFTER_TABLES == (0.20501007820990225, 0.07934050916901825, 0.4226526201123022,
                                   0.4000017720919793, 0.9289899022432522)
    rng = N.drand48_after_tables()
    assert tuple(rng.next() for _ in range(5)) == N.RAND_AFTER_TABLES


def test_crc_table_check_values() -> None:
    t = N.CRC16_TABLE
    assert t.shape == (256,)
    assert (int(t[1]), int(t[128]), int(t[255])) == (0xC0C1, 0xA001, 0x4040)


def test_crc_of_the_value_bytes() -> None:
    crcs = [N.crc16(struct.pack("<3d", *(3 * (i * 0.12345,)))) for i in range(8)]
    assert crcs == [0, 25938, 21871, 60927, 50535, 37809, 7652, 34394]


def test_value_table_check_values() -> None:
    r = N.VALUES
    assert r.shape == (267,) and r.dtype == np.float64
    assert r[:8].tolist() == [-1, -0.20843505859375, -0.332550048828125, 0.859344482421875, 0.542205810546875,
                              0.153839111328125, -0.7664794921875, 0.04962158203125]
    assert float(np.sum(r[:256])) == -0.89813232421875
    assert r[256:].tolist() == [-0.254638671875, -0.4041748046875, -0.70513916015625, -0.63885498046875,
                                0.048492431640625, -0.575164794921875, 0.31207275390625, 0.374359130859375,
                                -0.062774658203125, -0.136016845703125, -0.757080078125]


@pytest.mark.parametrize("table", [N.PERMUTATION, N.CRC16_TABLE, N.VALUES])
def test_tables_are_read_only(table: np.ndarray) -> None:
    with pytest.raises(ValueError):
        table[0] = 1


@pytest.fixture(scope="module")
def points() -> np.ndarray:
    return np.random.default_rng(20240611).uniform(-100.0, 100.0, size=(10_000, 3))


# 13.1 numpy ---------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("p", "expected"), NOISE_AT.items())
def test_noise_np_bit_for_bit(p: tuple[float, float, float], expected: float) -> None:
    assert float(N.noise_np(p)) == expected


def _noise_scalar(p: tuple[float, float, float]) -> float:
    """Section 8.2 read a second time, one point in plain Python floats and ints (C's double and int)."""
    h, r = N.PERMUTATION.tolist(), N.VALUES.tolist()
    ix, iy, iz = (int(c + 1000000) for c in p)
    fx, fy, fz = (c + 1000000 - i for c, i in zip(p, (ix, iy, iz)))
    sx, sy, sz = ((f * f) * (3.0 - 2.0 * f) for f in (fx, fy, fz))
    tx, ty, tz = 1 - sx, 1 - sy, 1 - sz
    jx, jy, jz = ix + 1, iy + 1, iz + 1

    def value(a: int, b: int, c: int) -> float:
        return r[h[h[h[a & 4095] ^ (b & 4095)] ^ (c & 4095)] & 255]

    total = (tx * ty) * tz * value(ix, iy, iz)
    total += (sx * ty) * tz * value(jx, iy, iz)
    total += (tx * sy) * tz * value(ix, jy, iz)
    total += (sx * sy) * tz * value(jx, jy, iz)
    total += (tx * ty) * sz * value(ix, iy, jz)
    total += (sx * ty) * sz * value(jx, iy, jz)
    total += (tx * sy) * sz * value(ix, jy, jz)
    total += (sx * sy) * sz * value(jx, jy, jz)
    return total / 2 + 0.5


def test_noise_np_matches_a_scalar_reading_of_the_spec(points: np.ndarray) -> None:
    sample = points[:500]
    assert N.noise_np(sample).tolist() == [_noise_scalar(tuple(q)) for q in sample.tolist()]
    assert [_noise_scalar(p) for p in NOISE_AT] == list(NOISE_AT.values())


def test_noise_np_is_vectorised() -> None:
    got = N.noise_np(np.array([[P0, PH], [P1, P0]]))
    assert got.shape == (2, 2)
    assert got.tolist() == [[NOISE_AT[P0], NOISE_AT[PH]], [NOISE_AT[P1], NOISE_AT[P0]]]


def test_dnoise3_np() -> None:
    assert N.dnoise3_np(PH).tolist() == list(DNOISE_HALF)


@pytest.mark.parametrize("k", range(1, 9))
def test_chaos_np_at_half(k: int) -> None:
    assert float(N.chaos_np(PH, k)) == CHAOS_HALF[k - 1]


def test_chaos_np_six_octaves() -> None:
    assert float(N.chaos_np(P1, 6)) == CHAOS_P1_6
    assert float(N.chaos_np(P1, 6.9)) == CHAOS_P1_6  # n is truncated


def test_chaos_np_zero_octaves_is_zero_per_point() -> None:
    assert N.chaos_np(np.zeros((4, 3)), 0).tolist() == [0.0] * 4


@pytest.mark.parametrize("n", [22, -1, float("nan"), float("inf")])
def test_chaos_rejects_octaves_outside_the_table(n: float) -> None:
    with pytest.raises(ValueError, match="chaos"):
        N.chaos_np(PH, n)


def test_bump_np() -> None:
    d = np.array(DNOISE_HALF)
    assert N.bump_np(0.3, 1.0, PH).tolist() == (0.3 * (2.0 * d - 1.0)).tolist()
    tpos = np.array([PH, P1])
    got = N.bump_np(np.array([0.3, 2.0]), np.array([1.0, 2.0]), tpos)
    assert got[1].tolist() == (2.0 * (2.0 * N.dnoise3_np(2.0 * np.array(P1)) - 1.0)).tolist()


# drjit --------------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def m():  # noqa: ANN201 - the drjit.llvm.ad namespace
    """drjit's llvm namespace, with the project's backend choice (libLLVM pinned before drjit loads)."""
    from renderfarm.scene import backend

    choice = backend.choose("auto")
    if choice.variant == "scalar_rgb":
        pytest.skip("needs llvm")
    backend.activate(choice)
    import drjit as dr

    return dr.llvm.ad


def _vec(m, p: np.ndarray):  # noqa: ANN001, ANN202 - drjit
    p = np.atleast_2d(np.asarray(p, dtype=np.float64))
    return m.Array3f64(m.Float64(p[:, 0]), m.Float64(p[:, 1]), m.Float64(p[:, 2]))


def _np(v) -> np.ndarray:  # noqa: ANN001 - a drjit Float64 or Array3f64
    return np.array(v, dtype=np.float64)


def test_noise_dr_check_values(m) -> None:  # noqa: ANN001
    got = _np(N.noise_dr(m, _vec(m, np.array(list(NOISE_AT)))))
    assert got.tolist() == list(NOISE_AT.values())


def test_dnoise3_dr_check_value(m) -> None:  # noqa: ANN001
    assert _np(N.dnoise3_dr(m, _vec(m, PH))).ravel().tolist() == list(DNOISE_HALF)


def test_chaos_dr_check_values(m) -> None:  # noqa: ANN001
    assert [float(_np(N.chaos_dr(m, _vec(m, PH), k))[0]) for k in range(1, 9)] == list(CHAOS_HALF)
    assert float(_np(N.chaos_dr(m, _vec(m, P1), 6))[0]) == CHAOS_P1_6
    assert _np(N.chaos_dr(m, _vec(m, np.zeros((3, 3))), 0)).tolist() == [0.0] * 3
    with pytest.raises(ValueError, match="chaos"):
        N.chaos_dr(m, _vec(m, PH), 22)


def test_noise_dr_matches_numpy_bit_for_bit(m, points: np.ndarray) -> None:  # noqa: ANN001
    np.testing.assert_array_equal(_np(N.noise_dr(m, _vec(m, points))), N.noise_np(points), strict=True)


def test_dnoise3_dr_matches_numpy_bit_for_bit(m, points: np.ndarray) -> None:  # noqa: ANN001
    got = _np(N.dnoise3_dr(m, _vec(m, points)))  # drjit gives (3, n)
    np.testing.assert_array_equal(got.T, N.dnoise3_np(points), strict=True)


@pytest.mark.parametrize("k", [1, 6, 21])
def test_chaos_dr_matches_numpy_bit_for_bit(m, points: np.ndarray, k: int) -> None:  # noqa: ANN001
    np.testing.assert_array_equal(_np(N.chaos_dr(m, _vec(m, points), k)), N.chaos_np(points, k), strict=True)


def test_bump_dr_matches_numpy_bit_for_bit(m, points: np.ndarray) -> None:  # noqa: ANN001
    f1 = np.linspace(-2.0, 3.0, len(points))
    f2 = np.linspace(0.1, 7.3, len(points))
    want = N.bump_np(f1, f2, points)
    got = _np(N.bump_dr(m, m.Float64(f1), m.Float64(f2), _vec(m, points))).T
    np.testing.assert_array_equal(got, want, strict=True)
    np.testing.assert_array_equal(_np(N.bump_dr(m, 0.3, 1.7, _vec(m, points))).T, N.bump_np(0.3, 1.7, points),
                                  strict=True)

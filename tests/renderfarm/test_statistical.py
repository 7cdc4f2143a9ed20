"""Layer 3: the statistical check that holds across backends."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from renderfarm.checks.statistical import Estimate, estimate, t_two_sided_p, welch_test

ROOT = Path(__file__).resolve().parents[2]


def test_student_t_p_values_match_known_values() -> None:
    p = t_two_sided_p(np.array([2.0, 4.9, 1.96, 0.0, 3.0]), np.array([10.0, 31.0, 1e6, 5.0, 2.0]))
    assert p == pytest.approx([0.073388, 2.86e-5, 0.049996, 1.0, 0.0954], rel=2e-3)


def test_welch_test_has_few_false_alarms_and_finds_shifts() -> None:
    rng = np.random.default_rng(3)
    truth = rng.uniform(0.1, 1.0, (32, 32, 3))

    def renders(shift: float, k: int, seed: int) -> list[np.ndarray]:
        r = np.random.default_rng(seed)
        return [np.concatenate([truth + shift + r.normal(0, 0.05, truth.shape), np.ones((32, 32, 1))], axis=2)
                for _ in range(k)]

    reference = estimate(renders(0.0, 16, 1))
    alarms = sum(not welch_test(reference, estimate(renders(0.0, 16, 100 + i))).passed for i in range(20))
    assert alarms <= 1  # alpha 0.01 for the whole image
    assert not welch_test(reference, estimate(renders(0.03, 16, 7))).passed


def test_constant_values_compare_exactly() -> None:
    zero = np.zeros((4, 4, 3))
    ref = Estimate(np.full((4, 4, 3), 0.3), zero, 8)
    assert welch_test(ref, Estimate(np.full((4, 4, 3), 0.3), zero, 8)).passed
    assert not welch_test(ref, Estimate(np.full((4, 4, 3), 0.31), zero, 8)).passed


def _check(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "renderfarm.cli", "check", *args], capture_output=True, text=True,
                          timeout=600)


@pytest.mark.slow
def test_llvm_reference_scalar_candidate_passes_and_a_material_change_fails(tmp_path: Path) -> None:
    scene = tmp_path / "swing.bsdl3"
    scene.write_text((ROOT / "scenes" / "swing.bsdl3").read_text())
    ref = tmp_path / "ref"
    r = _check(str(scene), "--golden", str(ref), "--statistical", "--update", "--frames", "0,6")
    assert r.returncode == 0, r.stderr
    llvm = "llvm" in (ref / "statistical.json").read_text()
    r = _check(str(scene), "--golden", str(ref), "--statistical", "--variant", "scalar_rgb")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "scalar_rgb" in r.stdout
    if not llvm:
        pytest.skip("no LLVM backend here: the reference is scalar too")
    scene.write_text(scene.read_text().replace("diffuse [.2,.5,.2]", "diffuse [.2,.5,.25]"))
    r = _check(str(scene), "--golden", str(ref), "--statistical")
    assert r.returncode == 1 and "FAIL" in r.stdout

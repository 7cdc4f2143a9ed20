"""What keeps shader programs cheap (bench/README.md "Shaders") without changing a pixel: in the path
tracer the `boogashader` texture evaluates a program once per hit for both of the integrator's
calls (a memo on its inputs' variables) and only in packets that hold a hit (a symbolic `if`); in
the whitted integrator a 3-vector's components are evaluated and scattered in one kernel, not one
kernel per component each recomputing the program."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import bsdl
import materials.plugins as P
from bsdl.pose import pose
from renderfarm.frame.render import render_posed
from renderfarm.scene import backend
from renderfarm.scene.translate import RenderSettings

CORPUS = Path(__file__).resolve().parents[3] / "shared" / "corpus" / "shader"


@pytest.fixture(scope="module")
def mi():
    choice = backend.choose("auto")
    mitsuba = backend.activate(choice)
    if not choice.variant.startswith(("llvm", "cuda")):
        pytest.skip("the memo and the packet test are for the JIT variants")
    return mitsuba


def _path_render(mi, name: str) -> np.ndarray:  # noqa: ANN001
    path = CORPUS / f"{name}.bsdl3"
    if not path.exists():
        pytest.skip(f"no corpus scene {path.name}")
    settings = RenderSettings(spp=2, resolution=(40, 40), denoise=False)
    return render_posed(pose(bsdl.parse(path), 0.0), settings, mi).image


# checkers: four BSDFs (a dispatched call) and programs with a literal 0 colour component (the
# drjit case ShaderTexture._run works around); marbleSphere: one BSDF, called directly.
@pytest.mark.parametrize("name", ["marbleSphere", "checkers"])
def test_memo_and_packet_test_change_no_pixel(mi, monkeypatch, name: str) -> None:  # noqa: ANN001
    runs = []
    colour = P.ShaderChain.colour

    def counted(self, m, si, traced):  # noqa: ANN001, ANN202
        runs.append(traced)
        return colour(self, m, si, traced)

    monkeypatch.setattr(P.ShaderChain, "colour", counted)
    fast = _path_render(mi, name)
    fast_runs = len(runs)
    shader = P._CLASSES[mi.variant()]["shader"]
    monkeypatch.setattr(P._Memo, "get", lambda self, inputs: None)
    monkeypatch.setattr(shader, "_run", lambda self, si: mi.Color3f(self.chain.evaluate(self.m, si, self.mode)))
    runs.clear()
    plain = _path_render(mi, name)
    assert np.array_equal(fast, plain)
    assert fast_runs * 2 == len(runs)  # eval_pdf and sample of each bounce share one evaluation


def test_memo_misses_on_other_variables(mi) -> None:  # noqa: ANN001
    memo = P._Memo()
    p = mi.Point3f([0.0, 1.0], [2.0, 3.0], [4.0, 5.0])
    memo.put((p,), "value")
    assert memo.get((mi.Point3f(p),)) == "value"  # the same variables
    assert memo.get((mi.Point3f([0.0, 1.0], [2.0, 3.0], [4.0, 5.0]),)) is None  # equal numbers, other variables
    assert memo.get((0.0,)) is None  # not a JIT array: never shared


def test_three_vectors_are_gathered_and_scattered_in_one_kernel(mi) -> None:  # noqa: ANN001
    import drjit as dr

    from renderfarm.frame.lanes import put, take

    m = __import__(mi.Float.__module__, fromlist=["_"])
    x = dr.arange(m.Float64, 1000)
    values = m.Array3f64(dr.sin(x), dr.sin(x) + 1.0, dr.sin(x) + 2.0)  # shared work, unevaluated
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        dr.kernel_history()
        taken = take(dr, values, m.UInt([3, 1]))
        assert len([k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]) == 1
        target = dr.zeros(m.Array3f64, 4)
        y = dr.arange(m.Float64, 4)
        put(dr, target, m.Array3f64(dr.cos(y), dr.cos(y) + 1.0, dr.cos(y) + 2.0), dr.arange(m.UInt, 4))
        dr.eval(target)
        assert len([k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]) <= 2  # targets, scatters
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert np.allclose(taken.y.numpy(), np.sin([3.0, 1.0]) + 1.0)
    assert np.allclose(target.x.numpy(), np.cos(np.arange(4.0)))

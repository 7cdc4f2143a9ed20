"""materials: BSDL materials -> Mitsuba dicts, checked by tiny scalar_rgb renders and direct evaluation."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import materials as M
from bsdl import nodes as n
from bsdl.errors import Loc
from bsdl.pose import PosedMaterial
from materials import plugins
from materials.images import decode_with_pillow

LOC = Loc("test.bsdl3", 1, 1)
ROOT = Path(__file__).resolve().parents[2]


def mk(cls, **kw):
    return cls(cls.__name__.lower(), LOC, **kw)


def posed(*materials: n.Material, owner: np.ndarray | None = None) -> PosedMaterial:
    return PosedMaterial(tuple(materials), np.eye(4) if owner is None else owner)


def scale(s: float) -> n.Mat4:
    return (s, 0.0, 0.0, 0.0, 0.0, s, 0.0, 0.0, 0.0, 0.0, s, 0.0, 0.0, 0.0, 0.0, 1.0)


def translation(x: float, y: float, z: float) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


def render(mi, objects: dict, *, light=None, eye=(0, 0, 5), target=(0, 0, 0), up=(0, 1, 0), fov=40.0,
           res=16, spp=16, ortho=None) -> np.ndarray:
    """objects: name -> (shape dict, bsdf_for dict). light: (position, intensity)."""
    T = mi.ScalarTransform4f
    to_world = T().look_at(origin=list(eye), target=list(target), up=list(up))
    if ortho is None:
        sensor = {"type": "perspective", "fov": fov, "to_world": to_world}
    else:
        sensor = {"type": "orthographic", "to_world": to_world @ T().scale([ortho, ortho, 1.0])}
    sensor["film"] = {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"}}
    sensor["sampler"] = {"type": "independent", "sample_count": spp, "seed": 1}
    scene = {"type": "scene", "integrator": {"type": "path", "max_depth": 6}, "sensor": sensor}
    for name, (shape, bsdf) in objects.items():
        bsdf, emitter = M.split_emitter(bsdf)
        scene[name] = {**shape, "bsdf": bsdf, **({"emitter": emitter} if emitter else {})}
    if light is not None:
        scene["light"] = {"type": "point", "position": list(light[0]),
                          "intensity": {"type": "rgb", "value": [float(light[1])] * 3}}
    return np.array(mi.render(mi.load_dict(scene)))


def surface_point(mi, p, normal=(0.0, 0.0, 1.0)):
    si = mi.SurfaceInteraction3f()
    si.p = mi.Point3f(*p)
    si.n = mi.Normal3f(*normal)
    si.sh_frame = mi.Frame3f(si.n)
    si.wi = mi.Vector3f(0.0, 0.0, 1.0)
    return si


def checker_parity(p_tex: np.ndarray) -> np.ndarray:
    """True where BOOGA's k is odd, i.e. where the `even` texture applies."""
    k = np.floor(2 * p_tex).sum(axis=-1).astype(int)
    return k % 2 == 1


RED, BLUE = mk(n.Matte, diffuse=(0.9, 0.1, 0.1)), mk(n.Matte, diffuse=(0.1, 0.1, 0.9))
PLANE = {"type": "rectangle"}  # [-1, 1]^2 in z = 0, facing +z


# ------------------------------------------------------------------------------ renders


def test_matte_reflects_kd(mi):
    # A plane facing a light of intensity pi*r^2 at distance r returns kd (near the axis: cos ~ 1).
    r = 2.0
    img = render(mi, {"p": (PLANE, M.bsdf_for(posed(mk(n.Matte, diffuse=(0.6, 0.3, 0.1))), (0, 0, 0)))},
                 light=((0, 0, r), math.pi * r * r), eye=(0, 0, r), fov=4.0)
    assert np.allclose(img.mean(axis=(0, 1)), [0.6, 0.3, 0.1], rtol=0.01)


def test_phong_highlight_is_kd_plus_ks_at_the_mirror_direction(mi):
    kd, ks = (0.5, 0.1, 0.1), (0.4, 0.4, 0.4)
    sphere = {"type": "sphere", "radius": 1.0}
    light = ((0, 0, 5), math.pi * 16)  # distance 4 to the sphere's front point
    phong = render(mi, {"s": (sphere, M.bsdf_for(posed(mk(n.Phong, diffuse=kd, specular=ks, specpow=30)), (0, 0, 0)))},
                   light=light, fov=0.2, res=4)
    matte = render(mi, {"s": (sphere, M.bsdf_for(posed(mk(n.Matte, diffuse=kd)), (0, 0, 0)))}, light=light, fov=0.2,
                   res=4)
    assert np.allclose(matte.mean(axis=(0, 1)), kd, rtol=0.02)
    assert np.allclose(phong.mean(axis=(0, 1)), np.add(kd, ks), rtol=0.02)  # BOOGA: Kd*I*(N.L) + Ks*I*|R.V|^n


def test_phong_lobe_is_booga_classic(mi):
    bsdf = mi.load_dict(M.bsdf_for(posed(mk(n.Phong, diffuse=(0.2, 0.2, 0.2), specular=(1, 1, 1), specpow=5)),
                                   (0, 0, 0)))
    ctx = mi.BSDFContext()
    si = surface_point(mi, (0, 0, 0))
    si.wi = mi.Vector3f(0.6, 0.0, 0.8)
    for wo in ((-0.6, 0.0, 0.8), (0.0, 0.6, 0.8), (0.6, 0.0, 0.8), (0.8, 0.0, 0.6)):
        wo = mi.Vector3f(*wo)
        r_dot_v = -si.wi.x * wo.x - si.wi.y * wo.y + si.wi.z * wo.z
        expected = 0.2 * wo.z + abs(r_dot_v) ** 5  # f*cos*pi with I = pi: Kd(N.L) + Ks|R.V|^n
        assert bsdf.eval(ctx, si, wo)[0] * math.pi == pytest.approx(expected, rel=1e-5)
    # The |R.V| quirk: light opposite the mirror direction (R.V = -1) still gives the full Ks.
    si.wi = mi.Vector3f(0.8, 0.0, 0.6)
    assert bsdf.eval(ctx, si, mi.Vector3f(0.8, 0.0, 0.6))[0] * math.pi == pytest.approx(0.2 * 0.6 + 0.28 ** 5, rel=1e-4)


def test_phong_specpow_0_is_a_constant_ks(mi):
    bsdf = mi.load_dict(M.bsdf_for(posed(mk(n.Phong, diffuse=(0, 0, 0), specular=(0.3, 0.3, 0.3), specpow=0)),
                                   (0, 0, 0)))
    si = surface_point(mi, (0, 0, 0))
    for wo in ((0.0, 0.0, 1.0), (0.6, 0.0, 0.8), (-0.8, 0.0, 0.6)):
        assert bsdf.eval(mi.BSDFContext(), si, mi.Vector3f(*wo))[0] * math.pi == pytest.approx(0.3, rel=1e-5)


def test_whitted_mirror_reflects_what_is_in_front(mi):
    # Camera looks down at a mirror plane; behind the camera hangs a constant-coloured plane.
    mirror = mk(n.Whitted, diffuse=(0.9, 0.9, 0.9), reflectivity=1.0)
    backdrop = {"type": "rectangle", "to_world": mi.ScalarTransform4f().translate([0, 0, 6]).scale(20)}
    img = render(mi, {"m": (PLANE, M.bsdf_for(posed(mirror), (0, 0, 0))),
                      "b": (backdrop, M.bsdf_for(posed(mk(n.Constant, color=(0.2, 0.7, 0.4))), (0, 0, 0)))},
                 light=((0, 0, 3), 100.0), eye=(0, 0, 3), fov=10.0)
    assert np.allclose(img.mean(axis=(0, 1)), [0.2, 0.7, 0.4], rtol=1e-3)


@pytest.mark.parametrize(("t", "expected"), [(1.0, 1.0), (0.5, 0.25)])
def test_transparency_passes_light(mi, t, expected):
    # Each of the sphere's two surfaces passes t (index 1: no bending, no Fresnel); BOOGA too.
    glass = mk(n.Whitted, diffuse=(0, 0, 0), transparency=t, refraction_index=1.0)
    backdrop = {"type": "rectangle", "to_world": mi.ScalarTransform4f().translate([0, 0, -3]).scale(20)}
    img = render(mi, {"g": ({"type": "sphere", "radius": 1.0}, M.bsdf_for(posed(glass), (0, 0, 0))),
                      "b": (backdrop, M.bsdf_for(posed(mk(n.Constant, color=(0.8, 0.4, 0.2))), (0, 0, 0)))},
                 fov=4.0, spp=64)
    assert np.allclose(img.mean(axis=(0, 1)), np.multiply([0.8, 0.4, 0.2], expected), rtol=0.05)


def test_constant_shows_its_colour_without_lights(mi):
    img = render(mi, {"s": ({"type": "sphere"}, M.bsdf_for(posed(mk(n.Constant, color=(0.3, 0.5, 0.7))), (0, 0, 0)))},
                 fov=10.0)
    assert np.allclose(img, [0.3, 0.5, 0.7], rtol=1e-4)


def test_no_material_shows_the_background_colour_unlit(mi):
    img = render(mi, {"s": ({"type": "sphere"}, M.bsdf_for(None, (0.9, 0.8, 0.1)))}, light=((0, 0, 5), 1000.0),
                 fov=10.0)
    assert np.allclose(img, [0.9, 0.8, 0.1], rtol=1e-4)


def test_unlit_colour_is_two_sided_and_lights_nothing(mi):
    # A constant-coloured square seen from its back, above a white floor: the floor gets no glow.
    T = mi.ScalarTransform4f
    square = {"type": "rectangle", "to_world": T().translate([0, 0, 0.5]).rotate([1, 0, 0], 180).scale(0.3)}
    floor = {"type": "rectangle", "to_world": T().scale(3)}
    img = render(mi, {"q": (square, M.bsdf_for(posed(mk(n.Constant, color=(1, 1, 1))), (0, 0, 0))),
                      "f": (floor, M.bsdf_for(posed(mk(n.Matte, diffuse=(1, 1, 1))), (0, 0, 0)))},
                 eye=(0, 0, 4), fov=30.0, res=16, spp=32)
    assert np.allclose(img[8, 8], 1.0, rtol=1e-4)  # the square, from behind
    assert img[0, 0].max() == 0.0  # the floor: nothing lights it


def test_ambient_is_ka_times_a_unlit(mi):
    assert M.ambient_radiance([]) is None
    a = M.ambient_radiance([(0.3, (1, 1, 1)), (0.5, (0.2, 0.4, 0.0))])
    assert a == pytest.approx([0.4, 0.5, 0.3])
    matte = mk(n.Matte, ambient=(0.5, 0.4, 1.0), diffuse=(0.9, 0.9, 0.9))
    img = render(mi, {"s": ({"type": "sphere"}, M.bsdf_for(posed(matte), (0, 0, 0), ambient=a))}, fov=10.0)
    assert np.allclose(img, [0.2, 0.2, 0.3], rtol=1e-4)
    assert M.EMITTER_KEY not in M.bsdf_for(posed(matte), (0, 0, 0))  # no ambient lights: Ka counts 0


def test_checker_alternates_every_half_unit_and_honours_transforms(mi):
    # Orthographic top view of [-1, 1]^2 in the plane z = 0.25: 4x4 cells of 0.5, 8 px each.
    def cells(material: PosedMaterial) -> np.ndarray:
        T = mi.ScalarTransform4f
        plane = {"type": "rectangle", "to_world": T().translate([0, 0, 0.25])}
        img = render(mi, {"p": (plane, M.bsdf_for(material, (0, 0, 0)))}, light=((0, 0, 50), 1e4), eye=(0, 0, 5),
                     ortho=1.0, res=32, spp=4)
        return img[4::8, 4::8, 0] > img[4::8, 4::8, 2]  # red = even

    xs = (np.arange(4) - 1.5) * 0.5  # cell centres; image rows run down +y
    grid = np.stack(np.meshgrid(xs, xs[::-1], indexing="xy"), axis=-1)
    points = np.concatenate([grid, np.full((4, 4, 1), 0.25)], axis=-1)
    checker = mk(n.Checker, even=RED, odd=BLUE)
    assert (cells(posed(checker)) == checker_parity(points)).all()
    assert cells(posed(checker)).any() and not cells(posed(checker)).all()
    # The owner moves by half a cell in x: the pattern moves with it.
    moved = cells(posed(checker, owner=translation(0.5, 0, 0)))
    assert (moved == checker_parity(points - [0.5, 0, 0])).all()
    assert (moved != cells(posed(checker))).all()


def test_checker_cells_by_direct_evaluation(mi):
    rng = np.random.default_rng(3)
    points = rng.uniform(-2, 2, size=(200, 3))
    owner = translation(0.3, -0.2, 0.1) @ np.diag([1.0, 2.0, 1.0, 1.0])
    for transform, factor in ((n.IDENTITY, 1.0), (scale(0.1), 10.0)):
        material = posed(mk(n.Checker, even=RED, odd=BLUE, transform=transform), owner=owner)
        weight = mi.load_dict(M.bsdf_for(material, (0, 0, 0))["weight"])
        p_owner = (np.linalg.inv(owner) @ np.c_[points, np.ones(len(points))].T).T[:, :3]
        expected = checker_parity(p_owner * factor)  # scale .1: ten times smaller checks
        got = np.array([weight.eval_1(surface_point(mi, p)) for p in points]) > 0.5
        assert (got == expected).all()


def test_checker_cells_may_be_any_material(mi):
    checker = mk(n.Checker, even=mk(n.Constant, color=(0, 1, 0)),
                 odd=mk(n.Phong, diffuse=(0.2, 0.2, 0.2), specular=(1, 1, 1), specpow=10))
    d = M.bsdf_for(posed(checker), (0, 0, 0))
    assert d["bsdf_0"]["type"] == "boogaphong" and d[M.EMITTER_KEY]["radiance"]["type"] == "volume"
    emission = mi.load_dict(d[M.EMITTER_KEY]["radiance"])
    assert emission.eval(surface_point(mi, (0.25, 0.25, 0.75)))[1] == pytest.approx(1.0)  # k = 1: even
    assert emission.eval(surface_point(mi, (0.25, 0.25, 0.25)))[1] == pytest.approx(0.0)  # k = 0: odd


def test_texture_list_and_several_materials_last_wins(mi):
    plain = M.bsdf_for(posed(BLUE), (0, 0, 0))
    assert M.bsdf_for(posed(RED, BLUE), (0, 0, 0)) == plain
    assert M.bsdf_for(posed(mk(n.TextureList, items=(RED, BLUE))), (0, 0, 0)) == plain
    assert M.material_key(posed(mk(n.TextureList, items=(RED, BLUE)))) == M.material_key(posed(BLUE))
    missing = mk(n.PolygonMapper, image="nope.ppm", image_path=None)
    assert M.bsdf_for(posed(BLUE, missing), (0, 0, 0)) == plain  # no image: the colour passes through
    assert "nope.ppm" in M.fallback_reason(posed(BLUE, missing))


def test_material_key_groups_equal_materials():
    a, b = posed(RED, owner=translation(1, 2, 3)), posed(mk(n.Matte, diffuse=(0.9, 0.1, 0.1)), owner=np.eye(4))
    assert M.material_key(a) == M.material_key(b)  # position-independent: owner not in the key
    assert M.material_key(posed(BLUE)) != M.material_key(posed(RED))
    assert M.material_key(None) == ("background",)
    checker = mk(n.Checker, even=RED, odd=BLUE)
    assert M.material_key(posed(checker)) == M.material_key(posed(checker))
    assert M.material_key(posed(checker)) != M.material_key(posed(checker, owner=translation(0.5, 0, 0)))
    hash(M.material_key(posed(checker)))


def test_shader_falls_back_to_grey_with_a_reason():
    shader = mk(n.Shader, program="marble.bsl", program_path="/x/marble.bsl")
    d = M.bsdf_for(posed(shader), (0, 0, 0))
    assert d == {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.5, 0.5, 0.5]}}
    assert "marble.bsl" in M.fallback_reason(posed(shader))
    assert M.fallback_reason(posed(RED)) is None and M.fallback_reason(None) is None


def test_netpbm_reader_skips_comments():
    data = b"P6\n# CREATOR: XV\n2 1\n# another\n255\n" + bytes([255, 0, 0, 0, 128, 255])
    assert np.allclose(decode_with_pillow(data), [[[1, 0, 0], [0, 128 / 255, 1]]])
    assert np.allclose(decode_with_pillow(b"P3 1 1 # c\n 4 4 2 0"), [[[1, 0.5, 0]]])
    assert np.allclose(decode_with_pillow(b"P5 2 1 255\n" + bytes([0, 51])), [[[0] * 3, [0.2] * 3]])


def test_polygonmapper_projects_the_image_in_owner_space(mi, tmp_path):
    image = tmp_path / "two.ppm"
    image.write_bytes(b"P6\n# two pixels\n2 1\n255\n" + bytes([255, 0, 0, 0, 255, 0]))
    owner = translation(5, 0, 0)
    pm = mk(n.PolygonMapper, image="two.ppm", image_path=str(image), xratio=1.0)
    texture = mi.load_dict(M.bsdf_for(posed(pm, owner=owner), (0, 0, 0))["reflectance"])
    # N = z: s = N x X = (0, 1, 0), so u = y: pixel 0 (red) at u = 0.25, pixel 1 (green) at 0.75.
    for y, rgb in ((0.25, (1, 0, 0)), (0.75, (0, 1, 0)), (1.25, (1, 0, 0))):
        assert np.allclose(texture.eval(surface_point(mi, (5.3, y, 0.0))), rgb, atol=1e-5)


def test_builtin_only_mode_uses_no_python_plugins(mi, tmp_path):
    image = tmp_path / "one.ppm"
    image.write_bytes(b"P6 1 1 255\n" + bytes([51, 102, 153]))
    materials = [mk(n.Phong, diffuse=(0.2, 0.2, 0.2), specular=(1, 1, 1), specpow=30), mk(n.Constant, color=(1, 0, 0)),
                 mk(n.Checker, even=RED, odd=mk(n.Constant, color=(0, 1, 0))),
                 mk(n.PolygonMapper, image="one.ppm", image_path=str(image))]
    for m in materials:
        d = M.bsdf_for(posed(m), (0, 0, 0), ambient=(0.1, 0.1, 0.1), python_plugins=False)
        text = json.dumps(d, default=str)
        assert "booga" not in text, text
        bsdf, emitter = M.split_emitter(d)
        mi.load_dict(bsdf)
        if emitter is not None:
            assert emitter["type"] == "area"


def test_register_plugins_is_idempotent(mi, monkeypatch):
    """A second register_plugins() for the same variant registers nothing again."""
    registered = []
    for kind in ("bsdf", "texture", "emitter"):
        monkeypatch.setattr(mi, f"register_{kind}", lambda name, factory: registered.append(name))
    monkeypatch.setattr(plugins, "_REGISTERED", set())  # as in a fresh process
    M.register_plugins()
    first = list(registered)
    M.register_plugins()
    assert "boogaphong" in first and registered == first
    monkeypatch.undo()  # the real registrations (made by the fixture) are back
    assert mi.load_dict({"type": "boogaphong", "kd": {"type": "rgb", "value": [0.1, 0.2, 0.3]}}) is not None


# ------------------------------------------------------------------------------ llvm


def _llvm_env() -> dict:
    env = dict(os.environ)
    lib = os.path.join(sys.prefix, "lib", "libLLVM.so")
    if not env.get("DRJIT_LIBLLVM_PATH") and os.path.exists(lib):
        env["DRJIT_LIBLLVM_PATH"] = lib
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


_PROBE = """
import drjit as dr
if not dr.has_backend(dr.JitBackend.LLVM): raise SystemExit(3)
from drjit.llvm import Float
x = dr.arange(Float, 16)
print("OK", dr.sum(dr.minimum(x, 3.0) + dr.maximum(x, 1.0))[0])
"""

_LLVM_RENDER = """
import json, math, sys
import numpy as np
import mitsuba as mi
mi.set_variant("llvm_ad_rgb")
from bsdl import nodes as n
from bsdl.pose import PosedMaterial
import materials as M
M.register_plugins()
T = mi.ScalarTransform4f
def mat(m, owner=np.eye(4)): return PosedMaterial((m,), owner)
phong = n.Phong("phong", None, diffuse=(0.5, 0.1, 0.1), specular=(0.4, 0.4, 0.4), specpow=30, ambient=(0.2, 0.2, 0.2))
checker = n.Checker("checker", None, even=n.Constant("constant", None, color=(0, 1, 0)), odd=phong)
pm = n.PolygonMapper("polygonmapper", None, image="img.ppm", image_path=sys.argv[1])
out = {}
for name, m, shape in (("phong", phong, {"type": "sphere"}), ("checker", checker, {"type": "rectangle"}),
                       ("pm", pm, {"type": "rectangle"})):
    bsdf, em = M.split_emitter(M.bsdf_for(mat(m), (0, 0, 0), ambient=(0.5, 0.5, 0.5)))
    scene = mi.load_dict({"type": "scene", "integrator": {"type": "path"},
        "sensor": {"type": "perspective", "fov": 30 if name != "phong" else 0.2,
                   "to_world": T().look_at(origin=[0, 0, 5], target=[0, 0, 0], up=[0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": 16, "height": 16, "rfilter": {"type": "box"}},
                   "sampler": {"type": "independent", "sample_count": 16}},
        "light": {"type": "point", "position": [0, 0, 5], "intensity": {"type": "rgb", "value": [math.pi * 16] * 3}},
        "obj": {**shape, "bsdf": bsdf, **({"emitter": em} if em else {})}})
    img = np.array(mi.render(scene))
    out[name] = {"mean": img.mean(axis=(0, 1)).tolist(), "finite": bool(np.isfinite(img).all()),
                 "green": int(((img[..., 1] > 0.99) & (img[..., 0] < 0.01)).sum())}
print(json.dumps(out))
"""


@pytest.mark.integration
def test_python_plugins_work_with_wide_llvm_arrays(tmp_path):
    env = _llvm_env()
    probe = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, env=env, timeout=60)
    if probe.returncode != 0 or not probe.stdout.startswith("OK"):
        pytest.skip(f"no usable LLVM backend (probe rc {probe.returncode})")
    image = tmp_path / "img.ppm"
    image.write_bytes(b"P6\n# c\n2 1\n255\n" + bytes([255, 0, 0, 0, 0, 255]))
    run = subprocess.run([sys.executable, "-c", textwrap.dedent(_LLVM_RENDER), str(image)], capture_output=True,
                         text=True, env=env, timeout=120)
    assert run.returncode == 0, run.stderr[-3000:]
    out = json.loads(run.stdout.strip().splitlines()[-1])
    assert all(v["finite"] for v in out.values())
    # Phong at the mirror point: Kd + Ks + Ka*A.
    assert np.allclose(out["phong"]["mean"], [0.5 + 0.4 + 0.1, 0.1 + 0.4 + 0.1, 0.1 + 0.4 + 0.1], rtol=0.03)
    assert 0 < out["checker"]["green"] < 256  # constant green cells and phong cells
    assert out["pm"]["mean"][0] > 0.01 and out["pm"]["mean"][2] > 0.01 and out["pm"]["mean"][1] < 1e-3

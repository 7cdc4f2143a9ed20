"""materials: values outside what Mitsuba's BSDFs take (clamped, said once per texture), the
sRGB reading of colours, and the whitted BSDF's miss rule as plain dicts and direct evaluation."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import materials as M
from bsdl import nodes as n
from bsdl.errors import Loc
from bsdl.pose import PosedMaterial
from materials import plugins
from materials.images import load_rgb

LOC = Loc("scene.bsdl3", 7, 3)


def mk(cls, **kw):
    return cls(cls.__name__.lower(), LOC, **kw)


def posed(*materials: n.Material) -> PosedMaterial:
    return PosedMaterial(tuple(materials), np.eye(4))


def _values(d: dict, key: str) -> list[float]:
    return d[key]["value"]


def test_reflectances_above_one_are_clamped_and_emission_is_not() -> None:
    matte = M.bsdf_for(posed(mk(n.Matte, diffuse=(1, 0.5, 3), ambient=(2, 2, 2))), (0, 0, 0), ambient=(1, 1, 1))
    assert _values(matte, "reflectance") == [1.0, 0.5, 1.0]
    assert matte[M.EMITTER_KEY]["radiance"]["value"] == [2.0, 2.0, 2.0]  # Ka*A is emission: kept
    phong = M.bsdf_for(posed(mk(n.Phong, diffuse=(6.99, 1, -1), specular=(2, 2, 2), specpow=5)), (0, 0, 0))
    assert _values(phong, "kd") == [1.0, 1.0, 0.0] and _values(phong, "ks") == [2.0, 2.0, 2.0]  # ks is unbounded
    builtin = M.bsdf_for(posed(mk(n.Phong, diffuse=(2, 1, 1), specular=(2, 2, 2), specpow=5)), (0, 0, 0),
                         python_plugins=False)
    assert _values(builtin, "diffuse_reflectance") == [1.0, 1.0, 1.0]
    assert _values(builtin, "specular_reflectance") == [1.0, 1.0, 1.0]
    constant = M.bsdf_for(posed(mk(n.Constant, color=(3, 3, 3))), (0, 0, 0))
    assert constant[M.EMITTER_KEY]["radiance"]["value"] == [3.0, 3.0, 3.0]
    whitted = M.bsdf_for(posed(mk(n.Whitted, diffuse=(2, 2, 2), reflectivity=1.5, transparency=0.5,
                                  refraction_index=0.0)), (0, 0, 0))
    assert whitted["reflectivity"] == 1.0 and whitted["transparency"] == 0.5 and whitted["eta"] == 1.0
    assert _values(whitted["diffuse"], "reflectance") == [1.0, 1.0, 1.0]


def test_every_clamped_texture_is_said_once_with_its_file_and_line() -> None:
    hot = mk(n.Matte, diffuse=(1, 0.5, 3))
    cool = mk(n.Matte, diffuse=(0.5, 0.5, 0.5))
    checker = n.Checker("checker", Loc("scene.bsdl3", 9, 1), even=hot, odd=hot)
    warnings = M.range_warnings(posed(checker))
    assert warnings == ["scene.bsdl3:7:3: matte: the path tracer clamps diffuse [1, 0.5, 3] to [1, 0.5, 1] "
                        "(a surface cannot reflect more light than it receives)"]
    assert M.range_warnings(posed(cool)) == [] and M.range_warnings(None) == []
    assert M.range_warnings(posed(hot, cool)) == []  # the last texture decides the colour
    whitted = M.range_warnings(posed(mk(n.Whitted, diffuse=(0.5, 0.5, 0.5), reflectivity=2.0, transparency=0.5,
                                        refraction_index=-1.0)))
    assert len(whitted) == 1 and "reflectivity 2 to 1" in whitted[0] and "refractionIndex -1 to 1" in whitted[0]
    assert M.range_warnings(posed(mk(n.Constant, color=(5, 5, 5)))) == []


def test_clamped_materials_load_in_mitsuba(mi) -> None:
    for m in (mk(n.Matte, diffuse=(1, 0.5, 3)), mk(n.Phong, diffuse=(6.99, 1, 1), specular=(3, 3, 3), specpow=5),
              mk(n.Whitted, diffuse=(2, 2, 2), reflectivity=1.5, transparency=2.0, refraction_index=0.0),
              mk(n.PolygonMapper, image=None, reflectivity=3.0)):
        for python_plugins in (True, False):
            bsdf, _ = M.split_emitter(M.bsdf_for(posed(m), (0, 0, 0), python_plugins=python_plugins))
            mi.load_dict(bsdf)


def test_srgb_decodes_material_colours_only_when_asked() -> None:
    matte = mk(n.Matte, diffuse=(0.5, 0.5, 0.5), ambient=(0.5, 0.5, 0.5))
    plain = M.bsdf_for(posed(matte), (0, 0, 0), ambient=(1, 1, 1))
    decoded = M.bsdf_for(posed(matte), (0.3, 0.3, 0.3), ambient=(1, 1, 1), srgb=True)
    assert _values(plain, "reflectance") == [0.5, 0.5, 0.5]
    assert _values(decoded, "reflectance") == pytest.approx([0.21404114] * 3)
    assert decoded[M.EMITTER_KEY]["radiance"]["value"] == pytest.approx([0.21404114] * 3)  # Ka decoded, A as given
    constant = M.bsdf_for(posed(mk(n.Constant, color=(0.5, 1.0, 3.0))), (0, 0, 0), srgb=True)
    assert constant[M.EMITTER_KEY]["radiance"]["value"] == pytest.approx([0.21404114, 1.0, 12.8298333])
    untextured = M.bsdf_for(None, (0.3, 0.3, 0.3), srgb=True)  # the background arrives decoded already
    assert untextured[M.EMITTER_KEY]["radiance"]["value"] == [0.3, 0.3, 0.3]


def test_srgb_to_linear_is_the_iec_curve() -> None:
    assert M.srgb_to_linear([0.0, 0.04045, 1.0]).tolist() == pytest.approx([0.0, 0.04045 / 12.92, 1.0])
    assert float(M.srgb_to_linear([0.5])[0]) == pytest.approx(0.21404114)
    assert M.srgb_to_linear(np.float32([0.5])).dtype == np.float32


def test_images_are_decoded_for_srgb(tmp_path) -> None:
    path = tmp_path / "grey.ppm"
    path.write_bytes(b"P6\n# a comment\n2 1\n255\n" + bytes([128, 128, 128, 255, 0, 64]))
    codes = load_rgb(str(path))
    assert np.allclose(load_rgb(str(path), linear=True), M.srgb_to_linear(codes))
    assert codes[0, 0, 0] == pytest.approx(128 / 255)


def _wi(mi, si, d):
    si.wi = mi.Vector3f(*d)
    return si


def test_whitted_keeps_its_diffuse_where_the_mirror_ray_leaves_the_scene(mi) -> None:
    """The miss rule: a floor mirror (r 0.9) below a ceiling reflects it where the mirror ray hits,
    and is plain diffuse where the ray leaves the scene; unbound (no scene), every ray hits."""
    whitted = mk(n.Whitted, diffuse=(0.8, 0.8, 0.8), reflectivity=0.9)
    bsdf_dict, _ = M.split_emitter(M.bsdf_for(posed(whitted), (0, 0, 0)))
    scene = mi.load_dict({"type": "scene",
                          "floor": {"type": "rectangle", "to_world": mi.ScalarTransform4f().scale(10),
                                    "bsdf": bsdf_dict},
                          "ceiling": {"type": "rectangle", "to_world": mi.ScalarTransform4f().translate([0, 0, 2])
                                      .scale(1).rotate([1, 0, 0], 180)}})
    floor = next(s for s in scene.shapes() if isinstance(s.bsdf(), plugins._CLASSES["scalar_rgb"]["whitted"]))
    bsdf = floor.bsdf()
    si = mi.SurfaceInteraction3f()
    si.p = mi.Point3f(0, 0, 0)
    si.n = mi.Normal3f(0, 0, 1)
    si.sh_frame = mi.Frame3f(si.n)
    up = (0.0, 0.0, 1.0)
    grazing = (0.9, 0.0, 0.43588989)  # the mirror ray passes beside the small ceiling
    assert bsdf.weights(_wi(mi, si, up), True) == pytest.approx((0.1, 0.9, 0.0))  # unbound: as if it hit
    M.bind_scene(scene)
    assert bsdf.weights(_wi(mi, si, up), True) == pytest.approx((0.1, 0.9, 0.0))  # the ceiling is above
    assert bsdf.weights(_wi(mi, si, grazing), True) == pytest.approx((1.0, 0.0, 0.0))  # nothing there
    value = bsdf.eval(mi.BSDFContext(), _wi(mi, si, grazing), mi.Vector3f(0, 0, 1), True)
    assert np.allclose(value, 0.8 / np.pi)  # the whole diffuse term
    del scene, floor, bsdf
    M.release_unused_scenes()
    assert not plugins._BOUND  # nothing holds the scene any more: its reference cycle is broken


def test_bound_scenes_are_released_once_unused(mi) -> None:
    whitted = mk(n.Whitted, diffuse=(0.8, 0.8, 0.8), reflectivity=0.5)
    bsdf_dict, _ = M.split_emitter(M.bsdf_for(posed(whitted), (0, 0, 0)))

    def load():  # noqa: ANN202
        scene = mi.load_dict({"type": "scene", "floor": {"type": "rectangle", "bsdf": bsdf_dict}})
        M.bind_scene(scene)
        return scene

    first = load()
    assert sys.getrefcount(first) > plugins._UNUSED_REFCOUNT  # held here too
    second = load()
    assert len(plugins._BOUND) == 2  # both in use
    del first
    third = load()  # binding releases the unused first
    assert len(plugins._BOUND) == 2
    del second, third
    M.release_unused_scenes()
    assert not plugins._BOUND

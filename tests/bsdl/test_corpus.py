"""The example scenes in shared/corpus: every file parses (fragments only when included), and
GNU cpp and pcpp give the same scene."""

from __future__ import annotations

import dataclasses
import json
import re
import shutil
from pathlib import Path

import pytest

import bsdl
from bsdl import nodes as n
from bsdl.info import iter_nodes, summarize

CORPUS = Path(__file__).resolve().parents[3] / "shared" / "corpus"
HAVE_CPP = shutil.which("cpp") is not None
LARGE_SCENE = 256 * 1024  # bytes


def corpus_files() -> list:
    if not CORPUS.is_dir():
        return [pytest.param(None, marks=pytest.mark.skip(reason=f"no corpus at {CORPUS}"))]
    files = sorted([*CORPUS.rglob("*.bsdl3"), *CORPUS.rglob("*.inc")])
    # The city of Bern (1.1 MB) takes seconds: a large input, left out of `make test-fast`.
    return [pytest.param(f, id=str(f.relative_to(CORPUS)),
                         marks=[pytest.mark.integration] if f.stat().st_size > LARGE_SCENE else []) for f in files]


def code_of(path: Path) -> str:
    """The file without comments (roughly what the lexer sees)."""
    text = path.read_bytes().decode("latin-1")
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    return re.sub(r"//[^\n]*", " ", text)


# Non-empty files without `using 3D;` of their own or from an #include: meant to be included.
FRAGMENTS = {"bike/material.bsdl3", "city/color.inc"}


def is_fragment(path: Path) -> bool:
    return str(path.relative_to(CORPUS)) in FRAGMENTS


def comparable(value: object) -> object:
    """A node tree with locations reduced to file and line: node columns come from the
    preprocessed text, and GNU cpp squeezes blanks where pcpp does not."""
    if isinstance(value, bsdl.Loc):
        return (value.file, value.line)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return type(value).__name__, tuple((f.name, comparable(getattr(value, f.name))) for f in dataclasses.fields(value))
    if isinstance(value, tuple):
        return tuple(comparable(v) for v in value)
    return value


def without_engine(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k not in ("preprocessor", "bytes")}


@pytest.mark.parametrize("path", corpus_files())
def test_corpus_file_parses(path: Path) -> None:
    if is_fragment(path):
        with pytest.raises(bsdl.BSDLNameError) as info:
            bsdl.parse(path)
        err = info.value
        assert "using 3D;" in err.message
        assert Path(err.file).resolve() == path.resolve()
        assert err.line > 0 and err.source_line  # points at the first 3D keyword
        assert "#include" in err.message + (err.hint or "")
        return
    scene = bsdl.parse(path)
    assert isinstance(scene, bsdl.Scene)
    if not code_of(path).strip():
        assert scene.objects == ()
        return
    if "using 3D" in code_of(path) and path.suffix == ".bsdl3":
        assert scene.objects, "a scene without objects"
    # the corpus has no syntax errors and no stray characters
    assert not [w for w in scene.warnings if w.category is bsdl.BSDLSyntaxError]
    for w in scene.warnings:
        assert w.loc.line > 0
        assert Path(w.loc.file).exists()
        w.format()
    summary = summarize(scene)
    json.dumps(summary)
    assert summary["file"] == str(path)


@pytest.mark.parametrize("path", corpus_files())
def test_cpp_and_pcpp_give_the_same_scene(path: Path) -> None:
    if not HAVE_CPP:
        pytest.skip("GNU cpp not installed")
    results = {}
    for engine in ("cpp", "pcpp"):
        try:
            scene = bsdl.parse(path, preprocessor=engine)
        except bsdl.BSDLError as err:
            results[engine] = (type(err).__name__, err.message, err.file, err.line)
        else:
            assert scene.preprocessor == engine
            results[engine] = (without_engine(summarize(scene)), comparable(scene.objects),
                               [(w.message, w.loc.file, w.loc.line, w.loc.column) for w in scene.warnings])
    assert results["cpp"] == results["pcpp"]


def test_corpus_has_the_expected_files() -> None:
    if not CORPUS.is_dir():
        pytest.skip("no corpus")
    names = {str(p.relative_to(CORPUS)) for p in CORPUS.rglob("*.bsdl3")}
    assert {"primitives3D/sphere.bsdl3", "animation/swing.bsdl3", "bike/bike.bsdl3"} <= names
    for fragment in FRAGMENTS:
        code = code_of(CORPUS / fragment)
        assert "using" not in code and "#include" not in code and "define" in code


@pytest.mark.parametrize(
    ("fragment", "use", "diffuse"),
    [("bike/material.bsdl3", "metall", (0.9, 0.9, 0.95)), ("city/color.inc", "white", (0.9, 0.9, 0.9))],
)
def test_fragment_parses_when_included_by_a_scene_with_using_3d(fragment: str, use: str, diffuse: tuple,
                                                                 parse_scene) -> None:
    path = CORPUS / fragment
    if not path.exists():
        pytest.skip("no corpus")
    scene = parse_scene(f'using 3D;\n#include "{path}"\nsphere(1, [0,0,0]) {{ {use}; }};\n')
    assert scene.warnings == ()
    (sphere,) = scene.objects
    (material,) = sphere.materials
    assert isinstance(material, n.Whitted)
    assert material.diffuse == pytest.approx(diffuse)


def test_molecules_base_needs_the_including_scene(parse_scene) -> None:
    """base.inc says `using 3D;` but uses bond lengths the including scene defines."""
    path = CORPUS / "molecules" / "base.inc"
    if not path.exists():
        pytest.skip("no corpus")
    alone = bsdl.parse(path)
    assert any("rCC" in w.message for w in alone.warnings)
    scene = parse_scene(f"const rCC 0.7;\nconst rCH 0.5;\nconst rHH 0.4;\n#include \"{path}\"\natom_c;\nbond_ch;\n")
    assert scene.warnings == ()
    atom, bond = [o for o in scene.objects if isinstance(o, n.Instance)]
    assert atom.target.radius == pytest.approx(0.6614)
    assert [c.end for c in bond.target.items] == [(0.5, 0.0, 0.0), (1.0, 0.0, 0.0)]


def test_including_scenes_of_the_corpus() -> None:
    bike = CORPUS / "bike" / "bike.bsdl3"
    if not bike.exists():
        pytest.skip("no corpus")
    scene = bsdl.parse(bike)
    files = {Path(node.loc.file).name for node, _ in iter_nodes(scene.objects)}
    assert {"bike.bsdl3", "viewing.bsdl3"} <= files  # objects from the included files
    assert any(isinstance(node, n.Camera) for node, _ in iter_nodes(scene.objects))


def test_file_proxy_scene_of_the_corpus(monkeypatch: pytest.MonkeyPatch) -> None:
    scene_path = CORPUS / "proxies" / "file3d.bsdl3"
    if not scene_path.exists():
        pytest.skip("no corpus")
    monkeypatch.chdir(scene_path.parent)  # the original opened proxies relative to the working directory
    scene = bsdl.parse(scene_path)
    proxies = [node for node, _ in iter_nodes(scene.objects) if isinstance(node, n.FileProxy)]
    assert proxies
    assert any(p.content is not None and p.content.items for p in proxies)
    assert any(".wrl" in p.filename and p.content is not None and p.content.items for p in proxies)  # bsdl.vrml


def test_switch_with_numeric_string_in_corpus_style(parse_scene) -> None:
    """examples/examples3D/proxies/switch.bsdl3 writes sphere ("3", [0,0,0])."""
    scene = parse_scene('using 3D;\nswitch { on { sphere ("3", [0,0,0]); }; off { sphere (1, [0,0,0]); }; };\n')
    assert scene.objects[0].on_object.radius == 3.0

"""Files that a scene pulls in (`file` proxies, `#include`) are parsed with the caller's options."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

import bsdl
import bsdl.parser
from bsdl import nodes as n

HAVE_CPP = shutil.which("cpp") is not None
# GNU cpp predefines __GNUC__, pcpp does not: which object the part makes shows which one ran.
PART = "using 3D;\n#ifdef __GNUC__\nsphere(1, [0,0,0]);\n#else\nbox([0,0,0],[1,1,1]);\n#endif\n"


def _engines_used(monkeypatch: pytest.MonkeyPatch) -> list[tuple[str, str]]:
    """Record (file name, preprocessor asked for) of every file the parser preprocesses."""
    calls: list[tuple[str, str]] = []
    real = bsdl.parser.preprocess

    def recording(scene_file: str, diagnostics, engine: str = "auto"):  # noqa: ANN001, ANN202
        calls.append((Path(scene_file).name, engine))
        return real(scene_file, diagnostics, engine)

    monkeypatch.setattr(bsdl.parser, "preprocess", recording)
    return calls


@pytest.mark.parametrize("engine", ["pcpp", pytest.param("cpp", marks=pytest.mark.skipif(not HAVE_CPP, reason="no cpp"))])
def test_file_proxy_is_preprocessed_with_the_callers_choice(engine: str, write_scene,
                                                            monkeypatch: pytest.MonkeyPatch) -> None:
    write_scene('using 3D;\nfile "inner.bsdl3";\n', "middle.bsdl3")
    write_scene("using 3D;\nsphere(1, [0,0,0]);\n", "inner.bsdl3")
    calls = _engines_used(monkeypatch)
    scene = bsdl.parse(write_scene('using 3D;\nfile "middle.bsdl3";\n'), preprocessor=engine)
    assert calls == [("scene.bsdl3", engine), ("middle.bsdl3", engine), ("inner.bsdl3", engine)]
    assert scene.preprocessor == engine


@pytest.mark.skipif(not HAVE_CPP, reason="auto would choose pcpp as well")
def test_pcpp_reaches_a_file_proxy_where_auto_would_choose_cpp(write_scene) -> None:
    write_scene(PART, "part.bsdl3")
    path = write_scene('using 3D;\nfile "part.bsdl3";\n')
    (proxy,) = bsdl.parse(path, preprocessor="pcpp").objects
    assert [type(o) for o in proxy.content.items] == [n.Box]
    (proxy,) = bsdl.parse(path).objects
    assert [type(o) for o in proxy.content.items] == [n.Sphere]


def test_include_inside_a_file_proxy_uses_the_callers_choice(write_scene) -> None:
    write_scene(PART, "part.inc")
    write_scene('#include "part.inc"\n', "part.bsdl3")
    (proxy,) = bsdl.parse(write_scene('using 3D;\nfile "part.bsdl3";\n'), preprocessor="pcpp").objects
    assert [type(o) for o in proxy.content.items] == [n.Box]


def test_strict_reaches_a_file_proxy(write_scene) -> None:
    write_scene("using 3D;\nsphere(0, [0,0,0]);\n", "part.bsdl3")
    path = write_scene('using 3D;\nfile "part.bsdl3";\n')
    (warning,) = bsdl.parse(path).warnings
    assert warning.loc.file.endswith("part.bsdl3")
    with pytest.raises(bsdl.BSDLError) as info:
        bsdl.parse(path, strict=True)
    assert info.value.loc.file.endswith("part.bsdl3")

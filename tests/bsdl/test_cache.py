"""The persistent scene cache: a hit is the same scene, anything it depends on invalidates it,
and an entry that is not provably ours is never unpickled."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import threading
from collections.abc import Callable
from pathlib import Path

import pytest

import bsdl
import bsdl.cache
import bsdl.parser
from bsdl import nodes as n
from bsdl.errors import Diagnostics
from bsdl.preprocess import preprocess

HAVE_CPP = shutil.which("cpp") is not None
CORPUS = Path(__file__).resolve().parents[3] / "shared" / "corpus"
SPHERE = "using 3D;\nsphere(1, [0,0,0]);\n"
WARNS = "using 3D;\nsphere(0, [0,0,0]);\n"  # a zero radius is a warning, not an error


@pytest.fixture
def cache_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A private cache folder for this test; returns the folder the entries go to."""
    monkeypatch.setenv("RENDER_ANIM_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("RENDER_ANIM_NO_CACHE", raising=False)
    return tmp_path / "cache" / "scenes"


@pytest.fixture
def parses(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """The names of the files really parsed (scenes and file proxies), in order."""
    calls: list[str] = []
    real = bsdl.parser._parse_file

    def counting(scene_file: str, *args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        calls.append(Path(scene_file).name)
        return real(scene_file, *args, **kwargs)

    monkeypatch.setattr(bsdl.parser, "_parse_file", counting)
    return calls


def _entries(folder: Path) -> list[Path]:
    return sorted(folder.glob("*" + bsdl.cache.ENTRY_SUFFIX))


def _same(a: bsdl.Scene, b: bsdl.Scene) -> None:
    """Scenes are equal (warnings are exceptions, which compare by identity: compare their text)."""
    assert (a.path, a.objects, a.includes, a.preprocessor, a.source_bytes) == (
        b.path, b.objects, b.includes, b.preprocessor, b.source_bytes)
    assert [(type(w), w.format()) for w in a.warnings] == [(type(w), w.format()) for w in b.warnings]


# ------------------------------------------------------------------------------------ hits


def test_a_hit_is_the_same_scene_with_the_same_warnings_without_parsing(cache_dir: Path, parses: list[str],
                                                                        write_scene: Callable[..., Path]) -> None:
    path = write_scene(WARNS)
    first = bsdl.parse(path)
    second = bsdl.parse(path)
    assert parses == ["scene.bsdl3"]
    assert len(second.warnings) == 1
    _same(first, second)
    _same(second, bsdl.parse(path, cache=False))
    assert len(_entries(cache_dir)) == 1


def test_a_corpus_scene_round_trips(cache_dir: Path, parses: list[str]) -> None:
    path = CORPUS / "animation" / "walk.bsdl3"
    if not path.exists():
        pytest.skip(f"no corpus at {CORPUS}")
    first = bsdl.parse(path)
    _same(first, bsdl.parse(path))
    assert parses == ["walk.bsdl3"]


def test_a_hit_does_not_import_the_parser_machinery(cache_dir: Path, write_scene: Callable[..., Path]) -> None:
    path = write_scene(SPHERE)
    code = "import sys, bsdl; bsdl.parse(sys.argv[1]); print('lark' in sys.modules)"
    runs = [subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, check=True,
                           env=os.environ.copy()).stdout.strip() for _ in range(2)]
    assert runs == ["True", "False"]


def test_errors_are_not_cached(cache_dir: Path, parses: list[str], write_scene: Callable[..., Path]) -> None:
    path = write_scene("using 3D;\nsphere(1, [0,0,0]\n")
    for _ in range(2):
        with pytest.raises(bsdl.BSDLSyntaxError):
            bsdl.parse(path)
    assert parses == ["scene.bsdl3", "scene.bsdl3"]
    assert _entries(cache_dir) == []


# ---------------------------------------------------------------------------- invalidation


def test_a_changed_include_invalidates(cache_dir: Path, parses: list[str], write_scene: Callable[..., Path]) -> None:
    write_scene("sphere(1, [0,0,0]);\n", "part.inc")
    path = write_scene('using 3D;\n#include "part.inc"\n')
    assert [type(o) for o in bsdl.parse(path).objects] == [n.Sphere]
    write_scene("box([0,0,0], [1,1,1]);\n", "part.inc")
    assert [type(o) for o in bsdl.parse(path).objects] == [n.Box]
    write_scene("box([0,0,0], [1,1,1]); // only a comment changed: columns of messages may move\n", "part.inc")
    bsdl.parse(path)
    assert parses == ["scene.bsdl3"] * 3


@pytest.mark.parametrize("through", ["the proxy itself", "a file the proxy includes"])
def test_a_changed_file_proxy_invalidates(through: str, cache_dir: Path, parses: list[str],
                                          write_scene: Callable[..., Path]) -> None:
    """A hit checks every file the parse read: a `file` proxy and what it #includes."""
    if through == "the proxy itself":
        write_scene(SPHERE, "part.bsdl3")
        changed, box = "part.bsdl3", "using 3D;\nbox([0,0,0], [1,1,1]);\n"
    else:
        write_scene("sphere(1, [0,0,0]);\n", "inner.inc")
        write_scene('using 3D;\n#include "inner.inc"\n', "part.bsdl3")
        changed, box = "inner.inc", "box([0,0,0], [1,1,1]);\n"
    path = write_scene('using 3D;\nfile "part.bsdl3";\n')
    (proxy,) = bsdl.parse(path).objects
    assert [type(o) for o in proxy.content.items] == [n.Sphere]
    write_scene(box, changed)
    (proxy,) = bsdl.parse(path).objects
    assert [type(o) for o in proxy.content.items] == [n.Box]
    assert parses == ["scene.bsdl3", "part.bsdl3"] * 2


@pytest.mark.parametrize("material", ['shader ("prog.bsl", 1);', 'polygonmapper ("img.ppm", 2, 3, 45) { ambient [0,0,0]; };'])
def test_a_changed_program_or_image_invalidates(material: str, cache_dir: Path, parses: list[str],
                                                write_scene: Callable[..., Path]) -> None:
    name = "prog.bsl" if "shader" in material else "img.ppm"
    write_scene("one", name)
    path = write_scene(f"using 3D;\nsphere(1, [0,0,0]) {{ {material} }};\n")
    bsdl.parse(path)
    bsdl.parse(path)
    write_scene("two", name)
    bsdl.parse(path)
    assert parses == ["scene.bsdl3"] * 2


def test_a_name_that_now_resolves_invalidates(cache_dir: Path, write_scene: Callable[..., Path]) -> None:
    path = write_scene('using 3D;\nsphere(1, [0,0,0]) { shader ("prog.bsl", 1); };\n')
    missing = bsdl.parse(path)
    assert missing.objects[0].materials[0].program_path is None and len(missing.warnings) == 1
    write_scene("surface s() { Col = [1, 1, 1]; }\n", "prog.bsl")
    found = bsdl.parse(path)
    assert found.objects[0].materials[0].program_path is not None and found.warnings == ()


def test_a_name_that_now_resolves_next_to_the_scene_instead_of_the_working_directory_invalidates(
        cache_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, write_scene: Callable[..., Path]) -> None:
    workdir = tmp_path / "work"
    workdir.mkdir()
    (workdir / "prog.bsl").write_text("surface s() { Col = [1, 1, 1]; }\n")
    monkeypatch.chdir(workdir)
    path = write_scene('using 3D;\nsphere(1, [0,0,0]) { shader ("prog.bsl", 1); };\n', "scenes/scene.bsdl3")
    first = bsdl.parse(path).objects[0].materials[0].program_path
    assert Path(first).resolve() == (workdir / "prog.bsl").resolve()
    write_scene("surface s() { Col = [0, 0, 0]; }\n", "scenes/prog.bsl")
    second = bsdl.parse(path).objects[0].materials[0].program_path
    assert Path(second).resolve() == (tmp_path / "scenes" / "prog.bsl").resolve()


def test_the_working_directory_is_part_of_the_key(cache_dir: Path, parses: list[str], tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch,
                                                  write_scene: Callable[..., Path]) -> None:
    write_scene(SPHERE)
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        monkeypatch.chdir(tmp_path / folder)
        bsdl.parse("../scene.bsdl3")
    assert parses == ["scene.bsdl3"] * 2


@pytest.mark.parametrize("options", [{"strict": True}, {"preprocessor": "pcpp"}])
def test_strict_and_the_preprocessor_are_part_of_the_key(options: dict, cache_dir: Path, parses: list[str],
                                                         write_scene: Callable[..., Path]) -> None:
    path = write_scene(SPHERE)
    default = bsdl.parse(path)
    other = bsdl.parse(path, **options)
    assert parses == ["scene.bsdl3"] * 2
    if HAVE_CPP and "preprocessor" in options:
        assert (default.preprocessor, other.preprocessor) == ("cpp", "pcpp")
    bsdl.parse(path, **options)
    assert len(parses) == 2


def test_a_change_of_the_parsers_code_invalidates(cache_dir: Path, parses: list[str], monkeypatch: pytest.MonkeyPatch,
                                                  write_scene: Callable[..., Path]) -> None:
    path = write_scene(SPHERE)
    bsdl.parse(path)
    monkeypatch.setattr(bsdl.cache, "code_fingerprint", lambda: "edited")
    bsdl.parse(path)
    assert parses == ["scene.bsdl3"] * 2


# ---------------------------------------------------------------------- entries not trusted


def _truncate(data: bytes) -> bytes:
    return data[: len(data) // 2]


def _flip(data: bytes) -> bytes:
    i = len(data) - 10  # inside the pickle: only the MAC can tell
    return data[:i] + bytes([data[i] ^ 0x01]) + data[i + 1:]


def _garbage(data: bytes) -> bytes:
    return os.urandom(len(data))


@pytest.mark.parametrize("damage", [_truncate, _flip, _garbage, lambda data: b""], ids=["truncated", "flipped", "garbage", "empty"])
def test_a_damaged_entry_is_ignored_and_rewritten(damage: Callable[[bytes], bytes], cache_dir: Path,
                                                  parses: list[str], monkeypatch: pytest.MonkeyPatch,
                                                  write_scene: Callable[..., Path]) -> None:
    path = write_scene(WARNS)
    first = bsdl.parse(path)
    (entry,) = _entries(cache_dir)
    good = entry.read_bytes()
    entry.write_bytes(damage(good))
    unpickled: list[int] = []
    real = bsdl.cache._loads
    monkeypatch.setattr(bsdl.cache, "_loads", lambda payload: unpickled.append(1) or real(payload))
    _same(first, bsdl.parse(path))
    assert unpickled == []  # the damaged entry was never unpickled
    assert parses == ["scene.bsdl3"] * 2
    assert entry.read_bytes() == good  # rewritten
    _same(first, bsdl.parse(path))
    assert len(parses) == 2 and unpickled == [1]


def test_an_entry_for_another_key_is_ignored_and_rewritten(cache_dir: Path, parses: list[str],
                                                           write_scene: Callable[..., Path]) -> None:
    other = write_scene("using 3D;\nbox([0,0,0], [1,1,1]);\n", "other.bsdl3")
    path = write_scene(SPHERE)
    bsdl.parse(other)
    (foreign,) = _entries(cache_dir)
    bsdl.parse(path)
    (entry,) = set(_entries(cache_dir)) - {foreign}
    shutil.copyfile(foreign, entry)  # authentic, but another scene's
    assert [type(o) for o in bsdl.parse(path).objects] == [n.Sphere]
    assert parses == ["other.bsdl3", "scene.bsdl3", "scene.bsdl3"]
    assert [type(o) for o in bsdl.parse(path).objects] == [n.Sphere]
    assert len(parses) == 3


def test_an_entry_made_with_another_secret_is_never_unpickled(cache_dir: Path, parses: list[str],
                                                              monkeypatch: pytest.MonkeyPatch,
                                                              write_scene: Callable[..., Path]) -> None:
    path = write_scene(SPHERE)
    bsdl.parse(path)
    (cache_dir / bsdl.cache.SECRET_NAME).write_bytes(os.urandom(32))  # as if copied from another user
    monkeypatch.setattr(bsdl.cache, "_loads", lambda payload: pytest.fail("unpickled an entry with a wrong MAC"))
    bsdl.parse(path)
    assert len(parses) == 2


def test_an_entry_naming_a_foreign_class_is_not_loaded() -> None:
    # Even an authentic entry (a MAC made with our secret) may only rebuild scene classes.
    for payload in (b"cos\nsystem\n(S'echo pwned'\ntR.", b"cbsdl.preprocess\nsubprocess.run\n(S'true'\ntR.",
                    b"cbsdl.preprocess\nfind_cpp\n)R."):
        with pytest.raises(Exception, match="not a scene class"):
            bsdl.cache._loads(payload)


# ------------------------------------------------------------------------- unsafe folders


def test_a_folder_others_can_write_is_not_used(cache_dir: Path, parses: list[str],
                                               write_scene: Callable[..., Path]) -> None:
    path = write_scene(SPHERE)
    bsdl.parse(path)
    (entry,) = _entries(cache_dir)
    cache_dir.chmod(0o777)
    assert bsdl.cache.open_cache(None) is None
    bsdl.parse(path)
    bsdl.parse(write_scene(SPHERE, "other.bsdl3"))
    assert parses == ["scene.bsdl3", "scene.bsdl3", "other.bsdl3"]
    assert _entries(cache_dir) == [entry]  # nothing written there either


def test_a_folder_owned_by_someone_else_is_not_used(cache_dir: Path, parses: list[str],
                                                    monkeypatch: pytest.MonkeyPatch,
                                                    write_scene: Callable[..., Path]) -> None:
    path = write_scene(SPHERE)
    bsdl.parse(path)
    uid = os.geteuid()
    monkeypatch.setattr(os, "geteuid", lambda: uid + 1)
    bsdl.parse(path)
    assert len(parses) == 2


def test_a_secret_others_can_read_is_not_used(cache_dir: Path, parses: list[str], write_scene: Callable[..., Path]) -> None:
    path = write_scene(SPHERE)
    bsdl.parse(path)
    (cache_dir / bsdl.cache.SECRET_NAME).chmod(0o644)
    bsdl.parse(path)
    assert len(parses) == 2


def test_a_symlinked_folder_is_not_used(cache_dir: Path, tmp_path: Path) -> None:
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir(mode=0o700)
    cache_dir.parent.mkdir()
    cache_dir.symlink_to(elsewhere)
    assert bsdl.cache.open_cache(True) is None


def test_the_folder_and_the_secret_are_private(cache_dir: Path, write_scene: Callable[..., Path]) -> None:
    bsdl.parse(write_scene(SPHERE))
    assert cache_dir.stat().st_mode & 0o077 == 0
    assert (cache_dir / bsdl.cache.SECRET_NAME).stat().st_mode & 0o777 == 0o600
    assert len((cache_dir / bsdl.cache.SECRET_NAME).read_bytes()) == 32


# ---------------------------------------------------------------------- switches and bounds


def test_cache_false_never_touches_the_folder(cache_dir: Path, parses: list[str],
                                              write_scene: Callable[..., Path]) -> None:
    path = write_scene(SPHERE)
    bsdl.parse(path, cache=False)
    bsdl.parse(path, cache=False)
    assert not cache_dir.parent.exists()
    assert len(parses) == 2


def test_the_environment_switches_the_default_off(cache_dir: Path, monkeypatch: pytest.MonkeyPatch,
                                                  write_scene: Callable[..., Path]) -> None:
    monkeypatch.setenv("RENDER_ANIM_NO_CACHE", "1")
    bsdl.parse(write_scene(SPHERE))
    assert not cache_dir.parent.exists()
    bsdl.parse(write_scene(SPHERE), cache=True)
    assert len(_entries(cache_dir)) == 1


def test_the_cache_keeps_the_newest_entries(cache_dir: Path, monkeypatch: pytest.MonkeyPatch,
                                            write_scene: Callable[..., Path]) -> None:
    monkeypatch.setattr(bsdl.cache, "MAX_ENTRIES", 2)
    for i in range(4):
        path = write_scene(SPHERE, f"s{i}.bsdl3")
        bsdl.parse(path)
        entry = max(_entries(cache_dir), key=lambda p: p.stat().st_mtime_ns)
        os.utime(entry, (1000 + i, 1000 + i))  # distinct ages even on coarse clocks
    assert len(_entries(cache_dir)) == 2
    assert sorted(p.stat().st_mtime for p in _entries(cache_dir)) == [1002, 1003]


def test_user_cache_dir_follows_the_convention(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("RENDER_ANIM_CACHE_DIR", str(tmp_path / "x"))
    assert bsdl.cache.user_cache_dir() == tmp_path / "x"
    monkeypatch.delenv("RENDER_ANIM_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert bsdl.cache.user_cache_dir() == tmp_path / "xdg" / "render-anim"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert bsdl.cache.user_cache_dir() == Path.home() / ".cache" / "render-anim"


# ------------------------------------------------------------------------------ concurrency


def test_concurrent_writers_leave_a_valid_entry(cache_dir: Path, write_scene: Callable[..., Path]) -> None:
    path = write_scene(WARNS)
    scene = bsdl.parse(path, cache=False)
    cache = bsdl.cache.open_cache(True)
    assert cache is not None
    key = cache.key(str(path), preprocess(str(path), Diagnostics()), strict=False, preprocessor="auto")
    units = [bsdl.cache.ParsedUnit(str(path), "", (str(path),))]
    seen: list[object] = []

    def write_and_read() -> None:
        for _ in range(5):
            cache.save(key, scene, units)
            seen.append(cache.load(key))

    threads = [threading.Thread(target=write_and_read) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(s is not None for s in seen)  # no reader ever saw half an entry
    _same(scene, cache.load(key))
    assert list(cache_dir.glob(".tmp-*")) == []


def test_concurrent_processes_leave_a_valid_entry(cache_dir: Path, parses: list[str],
                                                  write_scene: Callable[..., Path]) -> None:
    path = write_scene(WARNS)
    code = "import sys, bsdl; print(len(bsdl.parse(sys.argv[1]).warnings))"
    procs = [subprocess.Popen([sys.executable, "-c", code, str(path)], stdout=subprocess.PIPE, text=True,
                              env=os.environ.copy()) for _ in range(3)]
    assert [p.communicate()[0].strip() for p in procs] == ["1"] * 3
    assert len(bsdl.parse(path).warnings) == 1
    assert parses == []  # a hit on what the processes wrote


def test_a_removed_working_directory_gives_no_key(cache_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                  write_scene: Callable[..., Path]) -> None:
    # (the parser itself needs a working directory: this is about the cache not adding a failure)
    path = str(write_scene(SPHERE))
    cache = bsdl.cache.open_cache(True)
    assert cache is not None
    source = preprocess(path, Diagnostics())
    gone = tmp_path / "gone"
    gone.mkdir()
    monkeypatch.chdir(gone)
    gone.rmdir()
    assert cache.key(path, source, strict=False, preprocessor="auto") is None

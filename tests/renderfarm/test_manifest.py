"""The manifest: a snapshot plus an fsynced journal, replayed on load and compacted."""

from __future__ import annotations

import json
from pathlib import Path

from renderfarm.farm import manifest as manifest_module
from renderfarm.farm.manifest import JOURNAL_NAME, MANIFEST_NAME, FrameRecord, Manifest


def record(i: int, fp: str = "f" * 24) -> FrameRecord:
    return FrameRecord(float(i), f"frame_{i}.exr", fp, 1000 + i, 0.25, "done", spp=4)


def test_records_survive_without_close_and_compact_into_the_snapshot(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setattr(manifest_module, "COMPACT_EVERY", 5)
    m = Manifest(tmp_path, "scene.bsdl3")
    for i in range(7):
        m.record(record(i))
    # Five records were folded into the snapshot, two wait in the journal.
    snapshot = json.loads((tmp_path / MANIFEST_NAME).read_text())
    assert snapshot["scene"] == "scene.bsdl3" and len(snapshot["frames"]) == 5
    assert len((tmp_path / JOURNAL_NAME).read_text().splitlines()) == 2
    # A process that dies here (no close) loses nothing: a new reader replays the journal.
    again = Manifest(tmp_path)
    assert sorted(r.frame for r in again.frames.values()) == [float(i) for i in range(7)]
    assert again.frames["frame_6.exr"].seed == 1006 and again.frames["frame_6.exr"].spp == 4
    # Re-recording a frame replaces it; close folds everything into the snapshot.
    m.record(record(3, fp="g" * 24))
    m.close()
    snapshot = json.loads((tmp_path / MANIFEST_NAME).read_text())
    assert len(snapshot["frames"]) == 7 and snapshot["frames"]["frame_3.exr"]["fingerprint"] == "g" * 24
    assert (tmp_path / JOURNAL_NAME).read_text() == ""


def test_a_torn_journal_line_is_ignored(tmp_path: Path) -> None:
    m = Manifest(tmp_path, "scene.bsdl3")
    m.record(record(0))
    m.record(record(1))
    with open(tmp_path / JOURNAL_NAME, "a") as fh:  # power lost in the middle of the third append
        fh.write('{"frame": 2.0, "file": "frame_2.exr", "finger')
    again = Manifest(tmp_path)
    assert sorted(again.frames) == ["frame_0.exr", "frame_1.exr"]
    again.close()
    assert sorted(json.loads((tmp_path / MANIFEST_NAME).read_text())["frames"]) == ["frame_0.exr", "frame_1.exr"]


def test_the_fingerprinted_versions_are_the_installed_ones(tmp_path: Path, monkeypatch) -> None:
    """versions() reads wheel folder names (fast, before the workers start); it must agree with
    importlib.metadata, and fall back to it where no such folder exists."""
    import importlib.metadata as md

    from renderfarm import versions as provenance

    for package in ("mitsuba", "drjit", "pyoidn"):
        assert provenance.versions()[package] == md.version(package)
    (tmp_path / "mitsuba-0.0.1.dist-info").mkdir()  # a stale copy earlier on the path wins, as it would for imports
    monkeypatch.setattr("sys.path", [str(tmp_path), "/nonexistent"])
    assert provenance._dist_info_version("mitsuba") == "0.0.1"
    assert provenance._dist_info_version("drjit") is None


def test_snapshots_grow_rarer_as_the_manifest_grows(tmp_path: Path, monkeypatch) -> None:
    """Compaction waits for COMPACT_EVERY records or a quarter of the frames, whichever is more:
    a long run rewrites its snapshot a logarithmic number of times, not every 256 frames."""
    monkeypatch.setattr(manifest_module, "COMPACT_EVERY", 4)
    m = Manifest(tmp_path, "scene.bsdl3")
    saves = []
    save = m.save
    monkeypatch.setattr(m, "save", lambda: (saves.append(len(m.frames)), save())[1])
    for i in range(200):
        m.record(record(i))
    # The first record writes the snapshot (it names the scene), then every 4, then every 25 %.
    assert saves[:4] == [1, 4, 8, 12] and len(saves) < 20, saves
    assert all(b - a >= max(4, a // 4) for a, b in zip(saves[1:], saves[2:])), saves
    assert sorted(r.frame for r in Manifest(tmp_path).frames.values()) == [float(i) for i in range(200)]

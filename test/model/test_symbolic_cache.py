"""The bridge runner: on-disk cache keyed by URDF content, errors that name the problem."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import PLANAR_URDF

from ff_planner.errors import BridgeError, ModelError
from ff_planner.model import load_chaser, symbolic
from ff_planner.model.symbolic import load_symbolic_model


@pytest.fixture
def fresh_memory(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(symbolic, "_memory_cache", {})


def test_cache_is_keyed_by_urdf_content(tmp_path: Path, fresh_memory: None) -> None:
    xml = PLANAR_URDF.read_text()
    a = load_symbolic_model(xml, "planar", cache_root=tmp_path)
    assert (a.directory / "manifest.json").is_file()
    assert a.directory.parent == tmp_path
    # Same content in memory: the same object; on disk: the same folder, not rebuilt.
    assert load_symbolic_model(xml, "planar", cache_root=tmp_path) is a
    stamp = (a.directory / "aba.casadi").stat().st_mtime_ns
    symbolic._memory_cache.clear()
    b = load_symbolic_model(xml, "planar", cache_root=tmp_path)
    assert b.directory == a.directory
    assert (b.directory / "aba.casadi").stat().st_mtime_ns == stamp
    # Other content, other root joint or other frames: other entries.
    c = load_symbolic_model(xml.replace('mass value="57.46"', 'mass value="58"'), "planar", cache_root=tmp_path)
    d = load_symbolic_model(xml, "free_flyer", cache_root=tmp_path)
    e = load_symbolic_model(xml, "planar", ["grasp_tool"], cache_root=tmp_path)
    assert len({a.key, c.key, d.key, e.key}) == 4
    assert e.frame_names == ["grasp_tool"]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([a.key, c.key, d.key, e.key])


def test_bad_urdf_is_a_model_error(tmp_path: Path, fresh_memory: None) -> None:
    with pytest.raises(ModelError, match="could not be parsed"):
        load_symbolic_model("<robot name='x'><link name='a'/><joint/></robot>", "planar", cache_root=tmp_path)
    assert list(tmp_path.iterdir()) == []  # nothing half-written is left in the cache


def test_unknown_frame_and_root(tmp_path: Path, fresh_memory: None) -> None:
    xml = PLANAR_URDF.read_text()
    with pytest.raises(ModelError, match="frame 'nope' is not in the URDF model"):
        load_symbolic_model(xml, "planar", ["nope"], cache_root=tmp_path)
    with pytest.raises(ModelError, match="root_joint must be"):
        load_symbolic_model(xml, "floating", cache_root=tmp_path)
    model = load_symbolic_model(xml, "planar", cache_root=tmp_path)
    with pytest.raises(ModelError, match="frame 'nope' has no symbolic functions"):
        model.frame_placement("nope")


def test_missing_bridge_says_how_to_build_it(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("FF_PLANNER_BRIDGE", str(tmp_path / "absent"))
    monkeypatch.setattr(symbolic.sys, "prefix", str(tmp_path))
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(BridgeError, match="make setup"):
        symbolic.find_bridge()


def test_chaser_errors_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(ModelError, match="cannot read URDF .*missing.urdf"):
        load_chaser(tmp_path / "missing.urdf", "planar", "grasp_tool")
    with pytest.raises(ModelError, match="grasp frame 'hand' does not exist"):
        load_chaser(PLANAR_URDF, "planar", "hand")

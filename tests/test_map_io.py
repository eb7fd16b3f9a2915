"""Map files: round trip, refusals (mismatch, truncation, pickles), atomic writes, resumable builds."""

from __future__ import annotations

import json
import os
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from cspace_ompl.errors import MapFileError, MapMismatch
from cspace_ompl.maps import build as build_mod
from cspace_ompl.maps.build import build_map
from cspace_ompl.maps.cells import make_certifier
from cspace_ompl.maps.selection import cached_map_path
from cspace_ompl.maps.grid import UniformGrid
from cspace_ompl.maps.io import (CELLS_FORMAT, FORMAT_VERSION, export_cells, load_cells, load_map,
                                 provenance_for, read_arrays, save_map)
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import Obstacle, Scene
from scene_helpers import planar_box

ROBOTS = Path("configs/robots")


@pytest.fixture(scope="module")
def setup():
    robot = load_robot(ROBOTS / "planar_2r.yaml")
    scene = Scene((planar_box("upper", -0.3, 0.3, 0.5, 0.8), planar_box("right", 0.6, 1.0, -0.2, 0.1)),
                  planar=True)
    cert = make_certifier(robot, scene, "link", "planar")
    grid = UniformGrid.build(cert, 24)
    prov = provenance_for(robot, scene, "grid", {"resolution": [24, 24]}, "link", "planar")
    return robot, scene, grid, prov


def test_provenance_records_inputs(setup):
    robot, scene, grid, prov = setup
    assert prov["robot_hash"] == robot.content_hash() and prov["scene_hash"] == scene.content_hash()
    assert prov["joints"] == ["joint1", "joint2"] and prov["bound"] == "link"
    assert prov["backend"] == "planar" and prov["params"] == {"resolution": [24, 24]}
    assert len(prov["q_fixed"]) == robot.model.nq
    assert {"cspace_ompl", "numpy", "pinocchio", "coal", "fcl", "ompl"} <= set(prov["versions"])
    assert prov["versions"]["numpy"] == np.__version__
    assert prov["created"]
    json.dumps(prov)


def test_round_trip(setup, tmp_path):
    robot, scene, grid, prov = setup
    path = save_map(grid, tmp_path / "m.npz", prov)
    back = load_map(path, robot=robot, scene=scene)
    assert isinstance(back, UniformGrid)
    a, b = grid.to_arrays(), back.to_arrays()
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k]), k
    recorded = dict(back.provenance)
    assert len(recorded.pop("arrays_sha256")) == 64  # save_map adds the arrays' digest
    assert recorded == json.loads(json.dumps(prov))
    Q = np.random.default_rng(1).uniform(-4, 4, size=(500, 2))
    assert np.array_equal(back.labels(Q), grid.labels(Q))
    raw = read_arrays(path)
    assert int(raw["format_version"]) == FORMAT_VERSION and str(raw["kind"]) == "grid"
    assert all(v.dtype.kind != "O" for v in raw.values())


def test_load_through_a_problem(setup, tmp_path):
    robot, scene, grid, prov = setup
    path = save_map(grid, tmp_path / "m.npz", prov)
    problem = SimpleNamespace(name="p", robot=robot, scene=scene, backend="coal")
    back = load_map(path, problem)
    assert back.certifier.distance.name == "planar"  # the stored backend by default
    assert np.array_equal(back.labels_flat, grid.labels_flat)
    assert load_map(path, problem, backend="coal").certifier.distance.name == "coal"
    with pytest.raises(MapFileError, match="records no problem"):
        load_map(path)


def test_load_through_the_recorded_problem_file(tmp_path):
    """Without robot and scene, the problem file named in the provenance is loaded and checked."""
    from cspace_ompl.problem import load_problem

    problem = load_problem("configs/problems/seed_2r.yaml")
    grid = build_map(problem.robot, problem.scene, method="grid", resolution=16, progress=False)
    prov = dict(grid.provenance, problem=str(problem.source))
    back = load_map(save_map(grid, tmp_path / "m.npz", prov))
    assert np.array_equal(back.labels_flat, grid.labels_flat)
    bad = dict(prov, problem=str(tmp_path / "missing.yaml"))
    with pytest.raises(MapFileError, match="cannot load the problem"):
        load_map(save_map(grid, tmp_path / "bad.npz", bad))


def test_map_for_another_scene_robot_or_joints_is_refused(setup, tmp_path):
    robot, scene, grid, prov = setup
    path = save_map(grid, tmp_path / "m.npz", prov)
    other_scene = Scene(scene.obstacles[:1], planar=True)
    with pytest.raises(MapMismatch, match="scene"):
        load_map(path, robot=robot, scene=other_scene)
    # Same joint names, other link lengths: another robot.
    yaml = tmp_path / "other_2r.yaml"
    yaml.write_text("type: planar_arm\nlinks: [1.0, 0.6]\nradius: 0.0\ncontinuous: true\n")
    with pytest.raises(MapMismatch, match="robot"):
        load_map(path, robot=load_robot(yaml), scene=scene)
    with pytest.raises(MapMismatch, match="joints"):
        load_map(path, robot=load_robot(ROBOTS / "planar_3r.yaml"), scene=scene)


def test_truncated_file_is_refused(setup, tmp_path):
    robot, scene, grid, prov = setup
    path = save_map(grid, tmp_path / "m.npz", prov)
    data = path.read_bytes()
    for cut in (len(data) // 2, len(data) - 30, 10):
        bad = tmp_path / f"cut{cut}.npz"
        bad.write_bytes(data[:cut])
        with pytest.raises(MapFileError):
            load_map(bad, robot=robot, scene=scene)


def test_garbage_and_missing_files_are_refused(setup, tmp_path):
    robot, scene, grid, prov = setup
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"definitely not a zip file" * 10)
    with pytest.raises(MapFileError):
        load_map(junk, robot=robot, scene=scene)
    with pytest.raises(MapFileError, match="not found"):
        load_map(tmp_path / "missing.npz", robot=robot, scene=scene)
    plain = tmp_path / "plain.npz"
    np.savez(plain, labels=np.zeros(3))  # an npz, but not a map
    with pytest.raises(MapFileError, match="not a cspace_ompl map"):
        load_map(plain, robot=robot, scene=scene)


def test_pickled_object_array_is_refused(setup, tmp_path):
    robot, scene, grid, prov = setup
    arrays = {k: v for k, v in grid.to_arrays().items()}
    arrays["provenance"] = np.array(json.dumps(prov))
    arrays["format_version"] = np.array(FORMAT_VERSION)
    arrays["labels"] = np.array([{"payload": "would run on unpickling"}], dtype=object)
    path = tmp_path / "evil.npz"
    np.savez(path, **arrays)  # object arrays are pickled inside the npz
    with pytest.raises(MapFileError, match="pickle"):
        load_map(path, robot=robot, scene=scene)


def test_write_is_atomic(setup, tmp_path, monkeypatch):
    robot, scene, grid, prov = setup
    path = tmp_path / "m.npz"
    save_map(grid, path, prov)
    before = path.read_bytes()

    def broken_savez(f, **arrays):
        f.write(b"PK\x03\x04 half a zip")
        raise OSError("disk full (simulated)")

    monkeypatch.setattr(np, "savez_compressed", broken_savez)
    with pytest.raises(OSError, match="simulated"):
        save_map(grid, path, prov)
    assert path.read_bytes() == before  # the old map is intact
    with pytest.raises(OSError):
        save_map(grid, tmp_path / "new.npz", prov)
    assert not (tmp_path / "new.npz").exists()  # no partial file under the final name
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.npz"]  # no temporary left behind


def test_export_cells(setup, tmp_path):
    robot, scene, grid, prov = setup
    path = export_cells(grid, tmp_path / "cells.npz")
    cells = load_cells(path)
    assert cells["lower"].shape == (24 * 24, 2) and cells["lower"].dtype == np.float64
    assert cells["upper"].dtype == np.float64 and cells["label"].dtype == np.uint8
    assert cells["joint_names"].tolist() == ["joint1", "joint2"]
    assert str(cells["format"]) == CELLS_FORMAT
    assert np.array_equal(cells["label"], grid.labels_flat)
    # Each exported cell's label is what the map says at the cell's centre.
    centres = (cells["lower"] + cells["upper"]) / 2
    assert np.array_equal(grid.labels(centres), cells["label"])


# ----------------------------------------------------------------------------- builds
def test_resume_equals_uninterrupted_build(setup, tmp_path, monkeypatch):
    robot, scene, grid, prov = setup
    ref = build_map(robot, scene, method="grid", resolution=40, backend="planar", progress=False)
    ckpt = tmp_path / "ckpt.npz"
    real_step = UniformGrid.build_step
    calls = {"n": 0}

    def interrupted(self, max_queries):
        calls["n"] += 1
        if calls["n"] == 4:
            raise KeyboardInterrupt
        return real_step(self, max_queries)

    monkeypatch.setattr(UniformGrid, "build_step", interrupted)
    with pytest.raises(KeyboardInterrupt):
        build_map(robot, scene, method="grid", resolution=40, backend="planar", progress=False,
                  checkpoint=ckpt, chunk=111)
    monkeypatch.setattr(UniformGrid, "build_step", real_step)
    partial = load_map(ckpt, robot=robot, scene=scene)
    assert partial.provenance["complete"] is False
    assert partial.build_progress() == (333, 1600)
    # Resuming with other parameters is refused.
    with pytest.raises(MapMismatch, match="build parameters"):
        build_map(robot, scene, method="grid", resolution=41, backend="planar", progress=False,
                  checkpoint=ckpt, resume=True)
    with pytest.raises(MapMismatch, match="build parameters"):
        build_map(robot, scene, method="grid", resolution=40, bound="joint", backend="planar",
                  progress=False, checkpoint=ckpt, resume=True)
    done = build_map(robot, scene, method="grid", resolution=40, backend="planar", progress=False,
                     checkpoint=ckpt, resume=True, chunk=500)
    a, b = ref.to_arrays(), done.to_arrays()
    for k in a:
        assert np.array_equal(a[k], b[k]), k
    assert done.provenance["complete"] is True
    assert load_map(ckpt, robot=robot, scene=scene).provenance["complete"] is True


def test_checkpoints_are_written_periodically(setup, tmp_path, monkeypatch):
    robot, scene, grid, prov = setup
    ckpt = tmp_path / "ckpt.npz"
    saves = []
    real = build_mod._save_checkpoint
    monkeypatch.setattr(build_mod, "_save_checkpoint",
                        lambda m, p, pr, complete: (saves.append(complete), real(m, p, pr, complete)))
    build_map(robot, scene, method="grid", resolution=20, backend="planar", progress=False,
              checkpoint=ckpt, checkpoint_every=0.0, chunk=100)
    assert saves.count(False) == 3 and saves[-1] is True  # 400 cells in 4 steps of 100


def test_progress_bar_on_stderr(setup, capsys):
    robot, scene, grid, prov = setup
    bar = build_mod.ProgressBar("grid", after=0.0)
    bar.update(0, 100)
    bar.update(50, 100, force=True)
    bar.close(100, 100)
    err = capsys.readouterr().err
    assert "100/100" in err and "/s" in err and "ETA" in err
    build_map(robot, scene, method="grid", resolution=8, backend="planar", progress=False)
    assert capsys.readouterr().err == ""


def test_cached_map_path(setup, tmp_path, monkeypatch):
    robot, scene, grid, prov = setup
    monkeypatch.setenv("CSPACE_OMPL_CACHE", str(tmp_path / "cache"))
    problem = SimpleNamespace(name="seed 2r", robot=robot, scene=scene)
    p1 = cached_map_path(problem, "grid", {"resolution": 64, "bound": "link"})
    p2 = cached_map_path(problem, "grid", {"resolution": 128, "bound": "link"})
    p3 = cached_map_path(problem, "grid", {"bound": "link", "resolution": 64})
    assert p1.parent == tmp_path / "cache" and p1.suffix == ".npz" and " " not in p1.name
    assert p1 != p2 and p1 == p3
    monkeypatch.delenv("CSPACE_OMPL_CACHE")
    assert str(cached_map_path(problem, "grid", {})).startswith(
        os.path.join(os.path.expanduser("~"), ".cache", "cspace_ompl"))


def same_arrays(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        x, y = np.asarray(a[k]), np.asarray(b[k])
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), k


@pytest.mark.parametrize("method, kwargs", [("tree", {"r_min": 0.05, "budget": 2500}),
                                            ("covering", {"samples": 1500, "seed": 3})])
def test_other_map_kinds_round_trip_and_resume(setup, tmp_path, monkeypatch, method, kwargs):
    """build_map dispatches to the tree / covering; their files load back and resume bit-identically."""
    robot, scene, grid, prov = setup
    ref = build_map(robot, scene, method=method, backend="planar", progress=False, **kwargs)
    cls = type(ref)
    path = save_map(ref, tmp_path / "m.npz", ref.provenance)
    back = load_map(path, robot=robot, scene=scene)
    assert type(back) is cls and back.kind == method
    same_arrays(ref.to_arrays(), back.to_arrays())
    cells = load_cells(export_cells(back, tmp_path / "cells.npz"))
    assert cells["label"].shape[0] == cells["lower"].shape[0] > 0

    ckpt = tmp_path / "ckpt.npz"
    real_step = cls.build_step
    calls = {"n": 0}

    def interrupted(self, max_queries):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real_step(self, max_queries)

    monkeypatch.setattr(cls, "build_step", interrupted)
    with pytest.raises(KeyboardInterrupt):
        build_map(robot, scene, method=method, backend="planar", progress=False, checkpoint=ckpt,
                  chunk=97, **kwargs)
    monkeypatch.setattr(cls, "build_step", real_step)
    assert load_map(ckpt, robot=robot, scene=scene).provenance["complete"] is False
    done = build_map(robot, scene, method=method, backend="planar", progress=False,
                     checkpoint=ckpt, resume=True, chunk=301, **kwargs)
    same_arrays(ref.to_arrays(), done.to_arrays())

"""Scene loading: our YAML (3-D and planar), MoveIt PlanningScene YAML, and every bad input."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

from cspace_ompl.errors import ConfigError, OpenMeshWarning
from cspace_ompl.scene import (
    BOX, CAPSULE, CYLINDER, MESH, PLANAR_HALF_HEIGHT, SPHERE, Obstacle, Scene, load_scene,
    parse_scene, quat_from_rpy, quat_multiply, quat_rotate,
)

REPO = Path(__file__).resolve().parents[1]


def _mbm_root() -> Path | None:
    for cand in (Path(__file__).resolve().parents[2] / "shared" / "mbm", Path("/work/shared/mbm")):
        if cand.is_dir():
            return cand
    return None


def _write(tmp_path: Path, text: str, name: str = "scene.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _matrix(q) -> np.ndarray:
    x, y, z, w = q
    return pin.Quaternion(w, x, y, z).toRotationMatrix()


# ---------------------------------------------------------------------------- rotations
def test_quat_from_rpy_matches_urdf_convention():
    rng = np.random.default_rng(0)
    for r, p, y in rng.uniform(-math.pi, math.pi, (50, 3)):
        q = quat_from_rpy(r, p, y)
        assert math.isclose(sum(c * c for c in q), 1.0, rel_tol=1e-12)
        assert q[3] >= 0
        np.testing.assert_allclose(_matrix(q), pin.rpy.rpyToMatrix(r, p, y), atol=1e-12)


def test_quat_multiply_and_rotate():
    rng = np.random.default_rng(1)
    for _ in range(20):
        a = quat_from_rpy(*rng.uniform(-3, 3, 3))
        b = quat_from_rpy(*rng.uniform(-3, 3, 3))
        v = tuple(rng.uniform(-1, 1, 3))
        np.testing.assert_allclose(_matrix(quat_multiply(a, b)), _matrix(a) @ _matrix(b), atol=1e-12)
        np.testing.assert_allclose(quat_rotate(a, v), _matrix(a) @ np.array(v), atol=1e-12)


# ---------------------------------------------------------------------------- our format, 3-D
def test_parse_3d_scene(tmp_path):
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "tri.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    p = _write(tmp_path, """
obstacles:
  - {name: table, type: box, size: [1.0, 2.0, 0.1], position: [0.5, 0, 0.3], rpy: [0, 0, 0.5]}
  - {type: box, min: [-1, -1, -1], max: [0, 1, -0.5]}
  - {type: box, size: [1, 1, 1], position: [0, 0, 3], quat: [0, 0, 2, 2]}
  - {type: sphere, radius: 0.1, position: [1, 2, 3]}
  - {type: cylinder, radius: 0.05, length: 0.4, position: [0, 1, 0], rpy: [1.5707963267948966, 0, 0]}
  - {type: capsule, radius: 0.02, length: 0.3, position: [0, 0, 1]}
  - {type: mesh, file: meshes/tri.obj, scale: 2, position: [0, 0, 0]}
  - {name: m2, type: mesh, file: meshes/tri.obj, scale: [1, 2, 3], position: [0, 0, 0], quat: [0, 0, 0, 1]}
""")
    with pytest.warns(OpenMeshWarning, match="is open") as caught:
        s = load_scene(p)
    assert len(caught) == 2 and caught[0].filename == __file__  # points at the caller
    assert isinstance(s, Scene) and not s.planar and s.source == str(p)
    assert [o.name for o in s.obstacles] == ["table", "box1", "box2", "sphere3", "cylinder4",
                                             "capsule5", "mesh6", "m2"]
    table, aabb, qbox, sph, cyl, cap, mesh, m2 = s.obstacles
    assert table.kind == BOX and table.size == (1.0, 2.0, 0.1) and table.position == (0.5, 0.0, 0.3)
    np.testing.assert_allclose(table.quat, (0, 0, math.sin(0.25), math.cos(0.25)), atol=1e-15)
    assert aabb.size == (1.0, 2.0, 0.5) and aabb.position == (-0.5, 0.0, -0.75)
    assert aabb.quat == (0.0, 0.0, 0.0, 1.0)
    np.testing.assert_allclose(qbox.quat, (0, 0, math.sqrt(0.5), math.sqrt(0.5)))  # normalised
    assert sph.kind == SPHERE and sph.size == (0.1,) and sph.position == (1.0, 2.0, 3.0)
    assert cyl.kind == CYLINDER and cyl.size == (0.05, 0.4)
    np.testing.assert_allclose(_matrix(cyl.quat) @ [0, 0, 1], [0, -1, 0], atol=1e-12)
    assert cap.kind == CAPSULE and cap.size == (0.02, 0.3)
    assert mesh.kind == MESH and mesh.size == (2.0, 2.0, 2.0) and not mesh.convex
    assert Path(mesh.mesh_file).is_absolute() and Path(mesh.mesh_file).is_file()
    assert mesh.closed is False and m2.closed is False  # one triangle: an open shell
    assert m2.size == (1.0, 2.0, 3.0)
    assert all(o.convex for o in s.obstacles[:6])


def test_content_hash_is_stable_and_geometry_sensitive(tmp_path):
    a = _write(tmp_path, "obstacles: [{type: sphere, radius: 0.1, position: [0, 0, 0]}]\n", "a.yaml")
    b = _write(tmp_path, "obstacles: [{type: sphere, radius: 0.2, position: [0, 0, 0]}]\n", "b.yaml")
    ha, hb = load_scene(a).content_hash(), load_scene(b).content_hash()
    assert ha == load_scene(a).content_hash() and ha != hb and len(ha) == 16


def test_empty_scene(tmp_path):
    assert load_scene(_write(tmp_path, "obstacles: []\n")).obstacles == ()
    assert load_scene(_write(tmp_path, "obstacles: []\nplanar: true\n")).planar


# ---------------------------------------------------------------------------- planar lifting
def test_planar_scene_is_lifted_to_3d(tmp_path):
    p = _write(tmp_path, """
obstacles:
  - {type: box, min: [0.6, -0.2], max: [1.0, 0.1]}
  - {type: box, size: [0.4, 0.2], position: [1, 2], yaw: 0.3}
  - {type: box, size: [0.4, 0.2], position: [1, 2], rpy: [0, 0, 0.3]}
  - {type: sphere, radius: 0.25, position: [3, 4]}
  - {type: cylinder, radius: 0.5, position: [-1, 0]}
""")
    s = load_scene(p)
    assert s.planar
    aabb, yawed, rpyed, disk, disk2 = s.obstacles
    h2 = 2 * PLANAR_HALF_HEIGHT
    assert aabb.kind == BOX
    np.testing.assert_allclose(aabb.size, (0.4, 0.3, h2))
    np.testing.assert_allclose(aabb.position, (0.8, -0.05, 0.0))
    assert yawed.size == (0.4, 0.2, h2) and yawed.position == (1.0, 2.0, 0.0)
    np.testing.assert_allclose(yawed.quat, (0, 0, math.sin(0.15), math.cos(0.15)), atol=1e-15)
    assert rpyed.quat == yawed.quat
    assert disk.kind == CYLINDER and disk.size == (0.25, h2) and disk.position == (3.0, 4.0, 0.0)
    assert disk.name == "sphere3"
    assert disk2.kind == CYLINDER and disk2.size == (0.5, h2) and disk2.quat == (0, 0, 0, 1)


def test_repo_scenes_load():
    files = sorted((REPO / "configs" / "scenes").glob("*.yaml"))
    assert len(files) >= 7
    planar = {"seed_2r", "narrow_2r", "enclosed_2r", "maze_disk", "three_link"}
    for f in files:
        s = load_scene(f)
        assert s.obstacles, f
        assert s.planar == (f.stem in planar), f
    seed = load_scene(REPO / "configs" / "scenes" / "seed_2r.yaml")
    np.testing.assert_allclose(seed.obstacles[0].size[:2], (0.6, 0.3))
    np.testing.assert_allclose(seed.obstacles[0].position, (0.0, 0.65, 0.0))
    np.testing.assert_allclose(seed.obstacles[1].position, (0.8, -0.05, 0.0))


# ---------------------------------------------------------------------------- MoveIt format
def test_moveit_mbm_scene():
    root = _mbm_root()
    if root is None:
        pytest.skip("MotionBenchMaker data not found (../shared/mbm)")
    path = root / "panda" / "table_pick_panda" / "scene0001.yaml"
    s = load_scene(path)
    raw = yaml.safe_load(path.read_text())["world"]["collision_objects"]
    assert not s.planar and len(s.obstacles) == len(raw) == 12
    by_name = {o.name: o for o in s.obstacles}
    kinds = [o.kind for o in s.obstacles]
    assert kinds.count(BOX) == 10 and kinds.count(CYLINDER) == 2
    cube = next(o for o in raw if o["id"] == "Cube")
    ob = by_name["Cube"]
    assert ob.size == tuple(cube["primitives"][0]["dimensions"])
    np.testing.assert_allclose(ob.position, cube["primitive_poses"][0]["position"], atol=1e-15)
    np.testing.assert_allclose(ob.quat, cube["primitive_poses"][0]["orientation"], atol=1e-12)
    can = next(o for o in raw if o["id"] == "Can1")
    height, radius = can["primitives"][0]["dimensions"]
    assert by_name["Can1"].size == (radius, height)
    # bookshelf and box folders parse too
    for folder in ("bookshelf_small_panda", "box_panda"):
        assert load_scene(root / "panda" / folder / "scene0001.yaml").obstacles


def test_moveit_object_pose_composes_and_names(tmp_path):
    doc = {
        "world": {"collision_objects": [
            {"id": "shelf", "header": {"frame_id": "world"},
             "pose": {"position": {"x": 1.0, "y": 0.0, "z": 0.0},
                      "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(math.pi / 4),
                                      "w": math.cos(math.pi / 4)}},
             "primitives": [{"type": "box", "dimensions": [0.1, 0.2, 0.3]},
                            {"type": 2, "dimensions": [0.05]}],
             "primitive_poses": [
                 {"position": {"x": 0.5, "y": 0.0, "z": 0.2},
                  "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                 {"position": [0.0, 0.0, 1.0]}]},
            {"id": "post", "primitives": [{"type": "CYLINDER", "dimensions": [2.0, 0.1]}],
             "primitive_poses": [{"position": [3, 3, 1], "orientation": [0, 0, 0, 2]}]},
        ]},
        "robot_state": {"joint_state": {"name": [], "position": []}},
    }
    p = _write(tmp_path, yaml.safe_dump(doc))
    s = load_scene(p)
    assert [o.name for o in s.obstacles] == ["shelf_0", "shelf_1", "post"]
    box, ball, post = s.obstacles
    np.testing.assert_allclose(box.position, (1.0, 0.5, 0.2), atol=1e-12)  # rotated by 90 deg
    np.testing.assert_allclose(_matrix(box.quat), pin.rpy.rpyToMatrix(0, 0, math.pi / 2), atol=1e-12)
    assert ball.kind == SPHERE and ball.size == (0.05,)
    np.testing.assert_allclose(ball.position, (1.0, 0.0, 1.0), atol=1e-12)
    assert post.kind == CYLINDER and post.size == (0.1, 2.0) and post.quat == (0.0, 0.0, 0.0, 1.0)


# ---------------------------------------------------------------------------- errors
BAD_OURS = [
    # (obstacles YAML, field named in the error, words in the reason)
    ("[{type: cone, radius: 1, position: [0, 0, 0]}]", "obstacles[0].type", "valid: box, sphere"),
    ("[{radius: 1, position: [0, 0, 0]}]", "obstacles[0].type", "missing; valid: box"),
    ("[{type: sphere, position: [0, 0, 0]}]", "obstacles[0].radius", "missing"),
    ("[{type: sphere, radius: 1}]", "obstacles[0].position", "missing"),
    ("[{type: box, position: [0, 0, 0]}]", "obstacles[0].size", "missing"),
    ("[{type: box, min: [0, 0, 0]}]", "obstacles[0].max", "missing"),
    ("[{type: cylinder, radius: 1, position: [0, 0, 0]}]", "obstacles[0].length", "missing"),
    ("[{type: mesh, position: [0, 0, 0]}]", "obstacles[0].file", "missing"),
    ("[{type: box, size: [1, 1, 1], position: [0, 0, 0, 0]}]", "obstacles[0].position", "2 or 3"),
    ("[{type: box, size: [1, 1], position: [0, 0, 0]}]", "obstacles[0].size", "expected 3 numbers"),
    ("[{type: box, size: [1, 1, 1], position: [0, 0, 0], rpy: [0, 0]}]", "obstacles[0].rpy", "3"),
    ("[{type: box, size: [1, 1, 1], position: [0, 0, 0], quat: [0, 0, 1]}]", "obstacles[0].quat", "4"),
    ("[{type: sphere, radius: a, position: [0, 0, 0]}]", "obstacles[0].radius", "finite number"),
    ("[{type: sphere, radius: 1, position: [0, x, 0]}]", "obstacles[0].position[1]", "finite"),
    ("[{type: sphere, radius: .nan, position: [0, 0, 0]}]", "obstacles[0].radius", "finite"),
    ("[{type: sphere, radius: 1, position: [0, .nan, 0]}]", "obstacles[0].position[1]", "finite"),
    ("[{type: sphere, radius: 1, position: 3}]", "obstacles[0].position", "list"),
    ("[{type: box, size: [1, 0, 1], position: [0, 0, 0]}]", "obstacles[0].size[1]", "positive"),
    ("[{type: box, size: [1, -1, 1], position: [0, 0, 0]}]", "obstacles[0].size[1]", "positive"),
    ("[{type: sphere, radius: -0.1, position: [0, 0, 0]}]", "obstacles[0].radius", "positive"),
    ("[{type: sphere, radius: 0, position: [0, 0, 0]}]", "obstacles[0].radius", "positive"),
    ("[{type: capsule, radius: 0.1, length: 0, position: [0, 0, 0]}]", "obstacles[0].length",
     "positive"),
    ("[{type: box, min: [0, 0, 0], max: [1, 0, 1]}]", "obstacles[0].max", "axis y"),
    ("[{type: box, min: [0, 2], max: [1, 1]}]", "obstacles[0].max", "max must exceed min"),
    ("[{type: box, size: [1, 1, 1], position: [0, 0, 0], quat: [0, 0, 0, 0]}]", "obstacles[0].quat",
     "normalise"),
    ("[{type: mesh, file: nowhere.stl, position: [0, 0, 0]}]", "obstacles[0].file", "not found"),
    ("[{type: mesh, file: m.obj, scale: 0, position: [0, 0, 0]}]", "obstacles[0].scale", "positive"),
    ("[{type: mesh, file: m.obj, scale: [1, 1], position: [0, 0, 0]}]", "obstacles[0].scale", "3"),
    ("[{name: a, type: sphere, radius: 1, position: [0, 0, 0]},"
     " {name: a, type: sphere, radius: 1, position: [1, 0, 0]}]", "obstacles[1].name", "duplicate"),
    ("[{name: sphere1, type: sphere, radius: 1, position: [0, 0, 0]},"
     " {type: sphere, radius: 1, position: [1, 0, 0]}]", "obstacles[1].name", "duplicate"),
    ("[{type: sphere, radius: 1, position: [0, 0, 0]}, {type: sphere, radius: 1, position: [0, 0]}]",
     "obstacles[1].position", "planar or 3-D"),
    ("[{type: box, min: [0, 0], max: [1, 1]}, {type: box, min: [0, 0, 0], max: [1, 1, 1]}]",
     "obstacles[1].min", "planar or 3-D"),
    ("[{type: box, min: [0, 0], max: [1, 1, 1]}]", "obstacles[0].max", "expected 2 numbers"),
    ("[{type: box, size: [1, 1], position: [0, 0], rpy: [0.1, 0, 0]}]", "obstacles[0].rpy",
     "about z only"),
    ("[{type: box, size: [1, 1], position: [0, 0], quat: [0, 0, 0, 1]}]", "obstacles[0].quat",
     "not a field of a 2-D box"),
    ("[{type: box, size: [1, 1, 1], position: [0, 0, 0], yaw: 1}]", "obstacles[0].yaw",
     "not a field of a 3-D box"),
    ("[{type: box, size: [1, 1, 1], position: [0, 0, 0], rpy: [0, 0, 0], quat: [0, 0, 0, 1]}]",
     "obstacles[0].quat", "one orientation"),
    ("[{type: box, min: [0, 0, 0], max: [1, 1, 1], rpy: [0, 0, 1]}]", "obstacles[0].rpy",
     "axis-aligned"),
    ("[{type: capsule, radius: 1, length: 1, position: [0, 0]}]", "obstacles[0].position",
     "needs 3-D"),
    ("[{type: cylinder, radius: 1, length: 2, position: [0, 0]}]", "obstacles[0].length",
     "not a field of a 2-D cylinder"),
    ("[{type: sphere, radius: 1, position: [0, 0, 0], rpy: [0, 0, 1]}]", "obstacles[0].rpy",
     "orientation does not matter"),
    ("[{type: sphere, radius: 1, position: [0, 0, 0], colour: red}]", "obstacles[0].colour",
     "valid: name, type"),
    ("[{type: sphere, name: 7, radius: 1, position: [0, 0, 0]}]", "obstacles[0].name", "string"),
    ("[3]", "obstacles[0]", "mapping"),
    ("{a: 1}", "obstacles", "list"),
]


@pytest.mark.parametrize("obstacles, field, why", BAD_OURS)
def test_bad_obstacle_names_file_and_field(tmp_path, obstacles, field, why):
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    p = _write(tmp_path, f"obstacles: {obstacles}\n")
    with pytest.raises(ConfigError) as ei:
        load_scene(p)
    msg = str(ei.value)
    assert str(p) in msg and f": {field}:" in msg and why in msg, msg
    assert ei.value.field == field


def test_bad_top_level(tmp_path):
    p = _write(tmp_path, "obstacles: []\nobstacle_list: []\n")
    with pytest.raises(ConfigError, match="obstacle_list: unknown top-level field"):
        load_scene(p)
    p = _write(tmp_path, "obstacles: [{type: box, min: [0, 0], max: [1, 1]}]\nplanar: false\n")
    with pytest.raises(ConfigError, match="planar: says false"):
        load_scene(p)
    p = _write(tmp_path, "things: []\n")
    with pytest.raises(ConfigError, match="not a scene"):
        load_scene(p)
    p = _write(tmp_path, "- 1\n- 2\n")
    with pytest.raises(ConfigError, match="mapping at the top level"):
        load_scene(p)


def test_missing_and_malformed_files(tmp_path):
    missing = tmp_path / "nope.yaml"
    with pytest.raises(ConfigError) as ei:
        load_scene(missing)
    assert ei.value.path == str(missing) and ei.value.field == "" and "file not found" in str(ei.value)
    p = _write(tmp_path, "obstacles:\n  - {type: box, size: [1, 1\n  - x\n")
    with pytest.raises(ConfigError) as ei:
        load_scene(p)
    assert str(p) in str(ei.value) and "line " in ei.value.field and "malformed YAML" in str(ei.value)


def _moveit(objects) -> str:
    return yaml.safe_dump({"world": {"collision_objects": objects}})


_OK_POSE = {"position": [0, 0, 0], "orientation": [0, 0, 0, 1]}
BAD_MOVEIT = [
    ([{"id": "c", "primitives": [{"type": "cone", "dimensions": [1, 1]}], "primitive_poses": [_OK_POSE]}],
     "world.collision_objects[0].primitives[0].type", "cone primitives are not supported"),
    ([{"id": "c", "primitives": [{"type": 4, "dimensions": [1, 1]}], "primitive_poses": [_OK_POSE]}],
     "world.collision_objects[0].primitives[0].type", "cone"),
    ([{"id": "c", "primitives": [{"type": "torus", "dimensions": [1]}], "primitive_poses": [_OK_POSE]}],
     "world.collision_objects[0].primitives[0].type", "valid: box, sphere, cylinder"),
    ([{"id": "m", "meshes": [{"triangles": [], "vertices": []}], "mesh_poses": [_OK_POSE]}],
     "world.collision_objects[0].meshes[0].triangles", "at least one triangle"),
    ([{"id": "b", "primitives": [{"type": "box", "dimensions": [1, 1]}], "primitive_poses": [_OK_POSE]}],
     "world.collision_objects[0].primitives[0].dimensions", "expected 3 numbers"),
    ([{"id": "b", "primitives": [{"type": "cylinder", "dimensions": [1, 0]}],
       "primitive_poses": [_OK_POSE]}],
     "world.collision_objects[0].primitives[0].dimensions[1]", "positive"),
    ([{"id": "b", "primitives": [{"type": "box", "dimensions": [1, 1, 1]}], "primitive_poses": []}],
     "world.collision_objects[0].primitive_poses", "one pose per primitive"),
    ([{"id": "b", "primitives": [{"type": "box", "dimensions": [1, 1, 1]}],
       "primitive_poses": [{"position": [0, 0, 0], "orientation": [0, 0, 0, 0]}]}],
     "world.collision_objects[0].primitive_poses[0].orientation", "normalise"),
    ([{"id": "b", "primitives": [{"type": "box", "dimensions": [1, 1, 1]}],
       "primitive_poses": [{"position": {"x": 0, "y": 0}}]}],
     "world.collision_objects[0].primitive_poses[0].position.z", "missing"),
    ([{"primitives": [], "primitive_poses": []}], "world.collision_objects[0].id",
     "non-empty string"),
    ([{"id": "a", "primitives": [], "primitive_poses": []},
      {"id": "a", "primitives": [], "primitive_poses": []}],
     "world.collision_objects[1].id", "duplicate"),
]


@pytest.mark.parametrize("objects, field, why", BAD_MOVEIT)
def test_bad_moveit_names_file_and_field(tmp_path, objects, field, why):
    p = _write(tmp_path, _moveit(objects))
    with pytest.raises(ConfigError) as ei:
        load_scene(p)
    msg = str(ei.value)
    assert str(p) in msg and f": {field}:" in msg and why in msg, msg


def test_parse_scene_from_mapping():
    s = parse_scene({"obstacles": [{"type": "box", "min": [0, 0], "max": [1, 1]}]}, source="<test>")
    assert s.planar and s.source == "<test>"
    assert isinstance(s.obstacles[0], Obstacle)
    with pytest.raises(ConfigError, match="<test>: obstacles"):
        parse_scene({"obstacles": 3}, source="<test>")

"""MoveIt scenes as they come: meshes, planes, octomaps, attached objects, the allowed-collision
matrix, ``.scene`` files, and a Panda plan through such a scene, certified.

Oracles are independent of the code under test: poses against scipy's ``Rotation``, half-space
and octree distances against closed forms (a point's distance to a box, a body's support
function), coal against python-fcl, the octree bytes against a hand-decoded layout.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from cspace_ompl.attached import fit_robot
from cspace_ompl.distance import ExactDistance
from cspace_ompl.errors import ConfigError, OpenMeshWarning
from cspace_ompl.octomap import TREE_DEPTH, decode, encode_binary, encode_full, leaves_to_voxels
from cspace_ompl.planning import plan, verify
from cspace_ompl.problem import load_problem
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import HALFSPACE, MESH, OCTREE, Obstacle, Scene, load_scene

DATA = Path(__file__).parent / "data" / "moveit"
SCENE = DATA / "panda_scene.yaml"
PROBLEM = DATA / "panda_moveit.yaml"
BACKENDS = ("coal", "fcl")


@pytest.fixture(scope="module")
def problem(panda):
    return load_problem(PROBLEM, robot=panda)


def _write(tmp_path: Path, doc, name: str = "scene.yaml") -> Path:
    p = tmp_path / name
    p.write_text(doc if isinstance(doc, str) else yaml.safe_dump(doc))
    return p


def _pose(position, quat) -> tuple[np.ndarray, Rotation]:
    return np.asarray(position, dtype=float), Rotation.from_quat(quat)


# ---------------------------------------------------------------------------- world objects
def test_scene_shapes_and_composed_poses(problem):
    s = problem.scene
    by = {o.name: o for o in s.obstacles}
    assert set(by) == {"table_0", "table_1", "crate", "stl_block", "floor", "<octomap>"}
    raw = yaml.safe_load(SCENE.read_text())["world"]["collision_objects"]
    table = next(o for o in raw if o["id"] == "table")
    op = table["pose"]
    t0, R0 = _pose([op["position"][k] for k in "xyz"], [op["orientation"][k] for k in "xyzw"])
    for k, name in enumerate(("table_0", "table_1")):
        pp = table["primitive_poses"][k]
        t1, R1 = _pose(pp["position"], pp["orientation"])
        want_t, want_R = t0 + R0.apply(t1), R0 * R1  # MoveIt: pose * primitive_pose
        np.testing.assert_allclose(by[name].position, want_t, atol=1e-12)
        got = Rotation.from_quat(by[name].quat)
        assert (got.inv() * want_R).magnitude() < 1e-12
        assert by[name].group == "table"
    assert by["table_1"].kind == "cylinder" and by["table_1"].size == (0.025, 0.6)
    crate, stl = by["crate"], by["stl_block"]
    assert crate.kind == MESH and crate.vertices is not None and crate.closed is True
    assert stl.kind == MESH and Path(stl.mesh_file).name == "box.stl" and stl.closed is True
    floor = by["floor"]
    assert floor.kind == HALFSPACE and floor.size == (0.0, 0.0, 1.0, 0.0)
    assert floor.position == (0.0, 0.0, -0.55)
    octo = by["<octomap>"]
    assert octo.kind == OCTREE and octo.size == (0.05,) and octo.position == (0.35, -0.45, 0.75)
    V = np.array(octo.voxels)
    assert len(V) == 36 and math.isclose(float(np.sum(V[:, 3] ** 3)), 0.2 ** 3, rel_tol=1e-12)
    np.testing.assert_allclose((V[:, :3] - V[:, 3:] / 2).min(axis=0), 0.0, atol=1e-12)
    np.testing.assert_allclose((V[:, :3] + V[:, 3:] / 2).max(axis=0), 0.2, atol=1e-12)


def test_stl_file_and_inline_triangles_give_the_same_distances(tmp_path, panda):
    """box.stl (0.15 m cube) against the same cube as inline triangles, same pose."""
    cube = 0.075 * np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    tris = [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6],
            [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
    pose = {"position": [0.4, 0.1, 0.3], "orientation": [0.1, 0.2, 0.3, 0.9]}
    doc = {"world": {"collision_objects": [
        {"id": "a", "meshes": [{"file": str(DATA / "box.stl")}], "mesh_poses": [pose]},
        {"id": "b", "meshes": [{"vertices": [dict(zip("xyz", map(float, v))) for v in cube],
                                "triangles": [{"vertex_indices": t} for t in tris]}],
         "mesh_poses": [pose]}]}}
    s = load_scene(_write(tmp_path, doc))
    robot = panda
    rng = np.random.default_rng(3)
    Q = rng.uniform(robot.lower, robot.upper, (20, robot.n))
    # coal: both exact; fcl: both proved lower bounds from a pattern search, equal only roughly
    for backend, tol in (("coal", 2e-6), ("fcl", 1e-4)):
        ex = ExactDistance(robot, s, backend)
        D = ex.pair_distances_batch(Q)
        col = {(p.a, p.b): k for k, p in enumerate(ex.pairs) if not p.self_pair}
        G = len(robot.geom_model.geometryObjects)
        da = D[:, [col[(g, 0)] for g in range(G)]]
        db = D[:, [col[(g, 1)] for g in range(G)]]
        far = (da > 1e-3) & (db > 1e-3)
        np.testing.assert_allclose(da[far], db[far], atol=tol)
        assert np.array_equal(da <= 0, db <= 0)


def test_halfspace_distance_is_the_closed_form(panda):
    """Floor z <= -0.55 against the Panda's capsules and spheres: sd = min over the body of
    z + 0.55 (robot-obstacle pairs come first, geometry-major)."""
    # z_local + 0.25 <= 0 with the local frame at z = -0.3: the solid z <= -0.55, tilted
    # normals and offsets both matter
    floor = Obstacle("floor", HALFSPACE, (0.0, 0.0, 1.0, 0.25), (0.0, 0.0, -0.3))
    robot = panda
    scene = Scene((floor,))
    rng = np.random.default_rng(0)
    Q = rng.uniform(robot.lower, robot.upper, (30, robot.n))
    for backend in BACKENDS:
        D = ExactDistance(robot, scene, backend).pair_distances_batch(Q)
        for q, d in zip(Q, D):
            for g, (geom, M) in enumerate(zip(robot.geom_model.geometryObjects,
                                              robot.geometry_placements(q))):
                want = _lowest_point(geom.geometry, M) + 0.55
                assert abs(d[g] - want) < 1e-6, (backend, geom.name, d[g], want)


def _lowest_point(shape, M) -> float:
    """min z over a capsule or sphere (closed form: the lowest axis end minus the radius)."""
    kind = type(shape).__name__
    R, t = np.asarray(M.rotation), np.asarray(M.translation)
    if kind == "Sphere":
        return float(t[2] - shape.radius)
    assert kind == "Capsule", kind
    axis_z = abs(R[2, 2]) * shape.halfLength
    return float(t[2] - axis_z - shape.radius)


def test_octree_distance_is_the_minimum_over_its_cells():
    """A sphere against the octomap block: closed-form point-box distances, cell by cell."""
    s = load_scene(SCENE)
    octo = next(o for o in s.obstacles if o.kind == OCTREE)
    robot = load_robot("configs/robots/disk.yaml")  # one sphere of radius 0.2 moving in x, y
    scene = Scene((octo,))
    V = np.array(octo.voxels)
    rng = np.random.default_rng(1)
    for backend in BACKENDS:
        ex = ExactDistance(robot, scene, backend)
        for _ in range(40):
            q = rng.uniform([0.0, 0.0], [1.2, 0.6])
            centre = np.array([q[0], q[1], 0.0])
            local = centre - np.array(octo.position)
            gap = np.maximum(np.abs(local[None, :] - V[:, :3]) - V[:, 3:4] / 2, 0.0)
            want = float(np.min(np.linalg.norm(gap, axis=1))) - 0.2
            got = ex.distance(q)
            if want > 0:
                # coal exact; fcl never above the truth (+T), possibly below (hull bound)
                assert got <= want + 1e-6
                if backend == "coal":
                    assert got >= want - 1e-6
            else:
                assert got <= 0.0


def test_octomap_binary_and_full_encodings_decode_to_the_same_cells():
    mid = 1 << (TREE_DEPTH - 1)
    leaves = [(mid, mid, mid, TREE_DEPTH), (mid + 4, mid, mid, TREE_DEPTH - 2),
              (mid - 8, mid - 8, mid + 8, TREE_DEPTH - 3)]
    want = leaves_to_voxels(leaves, 0.1)
    for binary, data in ((True, encode_binary(leaves)), (False, encode_full(leaves))):
        got = decode("<t>", "data", data, 0.1, binary=binary)
        assert sorted(map(tuple, got)) == sorted(map(tuple, want))
    # hand-decoded: a root whose child 7 (+x, +y, +z) is inner, then ... an occupied leaf
    one = encode_binary([(mid, mid, mid, TREE_DEPTH)])
    assert one[:2] == bytes((0x00, 0xC0)) and one[-2:] == bytes((0x02, 0x00))
    np.testing.assert_allclose(decode("<t>", "d", one, 0.05, binary=True), [[0.025] * 3 + [0.05]])


@pytest.mark.parametrize("data, binary, why", [
    (bytes((0x00, 0xC0, 0x03)), True, "ends early"),
    (encode_binary([(1 << 15, 1 << 15, 1 << 15, 16)]) + b"\x00", True, "bytes after the end"),
    (bytes((0xFF, 0xFF)) * 40, True, "deeper than"),
    (bytes((0x00, 0xC0)) + bytes((0x03, 0x00)) * 20, True, "deeper than"),
    (b"\x00\x00\x80\x3f", False, "ends early"),
])
def test_damaged_octomap_data_is_refused(data, binary, why):
    with pytest.raises(ConfigError, match=why):
        decode("<t>", "data", data, 0.05, binary=binary)


def test_octomap_with_empty_data_is_no_obstacle_and_unknown_id_is_refused(tmp_path):
    base = {"world": {"collision_objects": [],
                      "octomap": {"octomap": {"binary": True, "id": "OcTree", "resolution": 0.05,
                                              "data": []}}}}
    assert load_scene(_write(tmp_path, base)).obstacles == ()
    base["world"]["octomap"]["octomap"].update(id="OcTreeStamped", binary=False, data=[0, 0, 0, 0, 0])
    with pytest.raises(ConfigError, match="octomap id 'OcTreeStamped' is not supported"):
        load_scene(_write(tmp_path, base))


def test_open_mesh_is_recorded_and_warned(tmp_path):
    doc = {"world": {"collision_objects": [{
        "id": "sheet", "meshes": [{"vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]],
                                   "triangles": [[0, 1, 2], [1, 3, 2]]}],
        "mesh_poses": [{"position": [0, 0, 1]}]}]}}
    with pytest.warns(OpenMeshWarning, match="sheet.*open"):
        s = load_scene(_write(tmp_path, doc))
    assert s.obstacles[0].closed is False
    # a closed mesh whose triangles run inconsistently (one flipped) is not closed either
    flipped = {"world": {"collision_objects": [{
        "id": "tet", "meshes": [{"vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]],
                                 "triangles": [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 3, 2]]}],
        "mesh_poses": [{"position": [0, 0, 0]}]}]}}
    with pytest.warns(OpenMeshWarning):
        assert load_scene(_write(tmp_path, flipped)).obstacles[0].closed is False


def test_operations_add_append_move_remove(tmp_path):
    box = {"type": "box", "dimensions": [0.1, 0.1, 0.1]}
    at = lambda x: {"position": [x, 0, 0]}  # noqa: E731
    objs = [
        {"id": "a", "primitives": [box], "primitive_poses": [at(0)], "operation": "ADD"},
        {"id": "b", "primitives": [box], "primitive_poses": [at(1)]},
        {"id": "a", "primitives": [box], "primitive_poses": [at(2)], "operation": 2},
        {"id": "b", "operation": "REMOVE"},
        {"id": "a", "pose": {"position": [0, 5, 0]}, "operation": "MOVE"},
    ]
    s = load_scene(_write(tmp_path, {"world": {"collision_objects": objs}}))
    assert [(o.name, o.position) for o in s.obstacles] == [("a_0", (0.0, 5.0, 0.0)),
                                                           ("a_1", (2.0, 5.0, 0.0))]
    for bad, why in (([{"id": "z", "operation": "REMOVE"}], "REMOVE of 'z'"),
                     ([{"id": "z", "operation": 3, "pose": at(0)}], "MOVE of 'z'"),
                     ([{"id": "z", "operation": "SPIN"}], "unknown operation")):
        with pytest.raises(ConfigError, match=why):
            load_scene(_write(tmp_path, {"world": {"collision_objects": bad}}))


# ---------------------------------------------------------------------------- .scene files
def test_scene_text_files_new_and_old_format():
    s = load_scene(DATA / "objects.scene")
    by = {o.name: o for o in s.obstacles}
    assert set(by) == {"shelf_0", "shelf_1", "ball", "wedge", "ground"}
    # object pose (0.5, 0.2, 0.1), 90 deg about z, then the shape at (0.1, 0, 0.15)
    np.testing.assert_allclose(by["shelf_1"].position, (0.5, 0.3, 0.25), atol=1e-12)
    assert by["shelf_1"].size == (0.02, 0.3)  # .scene cylinders are "radius length"
    assert by["wedge"].kind == MESH and by["wedge"].closed and len(by["wedge"].triangles) == 4
    assert by["ground"].kind == HALFSPACE and by["ground"].size == (0.0, 0.0, 1.0, 0.6)
    old = load_scene(DATA / "objects_old.scene")
    assert [o.name for o in old.obstacles] == ["pillar", "cube"]
    np.testing.assert_allclose(old.obstacles[1].position, (-0.6, 0.6, 0.3))


@pytest.mark.parametrize("text, field, why", [
    ("name\n* a\n1\nbox\n1 1\n", "line 5", "file ends early, expected a box size"),
    ("name\n* a\n1\nbox\n1 1 1\n0 0 0\n0 0 0 1\n0 0 0 0\n", "line 8", "ends early"),
    ("name\n* a\n1\ncone\n1 1\n0 0 0\n0 0 0 1\n0 0 0 0\n.\n", "line 4", "cone shapes"),
    ("name\n* a\n1\nbox\n1 -1 1\n0 0 0\n0 0 0 1\n0 0 0 0\n.\n", "line 5", "positive"),
    ("name\n* a\n1\nsphere\n1\n0 0 0\n0 0 0 0\n0 0 0 0\n.\n", "line 7", "normalise"),
    ("name\n* a\n1\nmesh\n3 1\n0 0 0\n1 0 0\n0 1 0\n0 1 7\n0 0 0\n0 0 0 1\n0 0 0 0\n.\n",
     "line 9", "out of range"),
    ("name\n+ a\n.\n", "line 2", "unknown marker"),
    ("", "", "empty file"),
])
def test_bad_scene_text(tmp_path, text, field, why):
    p = tmp_path / "bad.scene"
    p.write_text(text)
    with pytest.raises(ConfigError) as ei:
        load_scene(p)
    assert ei.value.field.startswith(field) and why in str(ei.value), str(ei.value)


# ---------------------------------------------------------------------------- attached objects
def test_attached_tool_moves_with_the_hand(problem, panda):
    robot = problem.robot
    k = robot.geometry_names.index("tool")
    hand = robot.model.getFrameId("panda_hand")
    rng = np.random.default_rng(2)
    for q in rng.uniform(robot.lower, robot.upper, (5, robot.n)):
        data = robot.model.createData()
        import pinocchio as pin

        pin.framesForwardKinematics(robot.model, data, robot.to_pin(q))
        M = data.oMf[hand]
        want = np.asarray(M.translation) + np.asarray(M.rotation) @ [0.0, 0.0, 0.13]
        np.testing.assert_allclose(robot.geometry_placements(q)[k].translation, want, atol=1e-12)
    assert robot.attached_ids[k] == "tool" and robot.collision_names[k] == "tool"
    assert robot.content_hash() != panda.content_hash()


def test_attached_tool_collides_with_the_world_and_not_with_its_touch_links(problem, panda):
    robot, scene = problem.robot, problem.scene
    k = robot.geometry_names.index("tool")
    names = robot.collision_names
    partners = {names[b if a == k else a] for a, b in robot.self_pairs if k in (a, b)}
    assert not partners & {"panda_hand", "panda_leftfinger", "panda_rightfinger", "panda_link7"}
    assert "panda_link6" not in partners  # allowed by the scene's matrix
    assert "panda_link2" in partners
    # configurations where only the tool reaches into an obstacle are in collision
    bare = panda
    rng = np.random.default_rng(8)
    Q = rng.uniform(robot.lower, robot.upper, (1500, robot.n))
    with_tool = ExactDistance(robot, scene, "coal")
    without = ExactDistance(bare, Scene(scene.obstacles), "coal")
    only_tool = [q for q, dw, db in zip(Q, with_tool.distance_batch(Q), without.distance_batch(Q))
                 if dw < -1e-3 and db > 1e-3]
    assert len(only_tool) >= 2
    for backend in BACKENDS:
        ex = ExactDistance(robot, scene, backend)
        for q in only_tool[:2]:
            c = ex.closest(q)
            assert c.distance <= 0 and "tool" in (c.link, c.other), c


def test_unfitted_robot_is_refused_and_overlapping_attachment_too(problem, panda, tmp_path):
    for backend in BACKENDS:
        with pytest.raises(ConfigError, match="does not carry this scene's attached objects"):
            ExactDistance(panda, problem.scene, backend)
    doc = yaml.safe_load(SCENE.read_text())
    doc["world"]["collision_objects"][2]["meshes"][0]["file"] = str(DATA / "box.stl")
    att = doc["robot_state"]["attached_collision_objects"][0]
    att["object"]["pose"]["position"] = [0.0, 0.0, 0.0]  # inside the hand
    att["touch_links"] = []
    p = _write(tmp_path, doc)
    with pytest.raises(ConfigError, match="overlaps 'panda_(hand|link7)'"):
        fit_robot(panda, load_scene(p))
    att["link_name"] = att["object"]["header"]["frame_id"] = "panda_hnad"
    with pytest.raises(ConfigError, match="no link 'panda_hnad'"):
        fit_robot(panda, load_scene(_write(tmp_path, doc)))


# ---------------------------------------------------------------------------- allowed collisions
def test_acm_drops_robot_object_and_robot_robot_pairs(problem):
    for backend in BACKENDS:
        ex = ExactDistance(problem.robot, problem.scene, backend)
        names = problem.robot.collision_names
        pairs = {(names[p.a], problem.scene.obstacles[p.b].name) for p in ex.pairs if not p.self_pair}
        assert ("panda_link0", "table_0") not in pairs and ("panda_link0", "table_1") not in pairs
        assert ("panda_link1", "table_0") in pairs and ("panda_link0", "crate") in pairs


def test_acm_default_entries_and_symmetry(tmp_path, panda):
    doc = {"world": {"collision_objects": [
        {"id": "wall", "primitives": [{"type": "box", "dimensions": [1, 1, 1]}],
         "primitive_poses": [{"position": [2, 0, 0]}]}]},
        "allowed_collision_matrix": {"entry_names": [], "entry_values": [],
                                     "default_entry_names": ["wall"],
                                     "default_entry_values": [True]}}
    s = load_scene(_write(tmp_path, doc))
    assert ExactDistance(panda, s).pairs == ExactDistance(panda, Scene(())).pairs  # wall allowed
    doc["allowed_collision_matrix"] = {"entry_names": ["a", "b"],
                                       "entry_values": [[False, True], [False, False]]}
    with pytest.raises(ConfigError, match="not symmetric"):
        load_scene(_write(tmp_path, doc))


def test_mbm_scene_acm_applies_to_the_panda(panda):
    root = Path("/work/shared/mbm/panda/table_pick_panda")
    if not root.is_dir():
        pytest.skip("MotionBenchMaker data not found (/work/shared/mbm)")
    from cspace_ompl.problem import load_mbm_problem

    p = load_mbm_problem(root / "request0001.yaml", robot=panda)
    names = p.robot.collision_names
    linked = {tuple(sorted((names[a], names[b]))) for a, b in p.robot.self_pairs}
    assert ("panda_link2", "panda_link6") not in linked  # the scene's matrix allows it
    assert ("panda_link2", "panda_link6") in {
        tuple(sorted((names[a], names[b]))) for a, b in panda.self_pairs}
    assert p.scene.content_hash() == "46eb3c8f492b909d"  # unchanged (tests/test_content_hashes)


# ---------------------------------------------------------------------------- planning
def test_backends_agree_on_collision_in_the_moveit_scene(problem):
    rng = np.random.default_rng(5)
    Q = rng.uniform(problem.robot.lower, problem.robot.upper, (60, problem.robot.n))
    coal_d = ExactDistance(problem.robot, problem.scene, "coal").distance_batch(Q)
    fcl_d = ExactDistance(problem.robot, problem.scene, "fcl").distance_batch(Q)
    clear = np.abs(coal_d) > 1e-4
    assert np.array_equal((coal_d <= 0)[clear], (fcl_d <= 0)[clear])
    assert np.all(fcl_d <= coal_d + 2e-6)  # fcl is never above coal beyond the tolerances


def test_panda_plans_through_a_moveit_scene_with_meshes_attached_object_and_octomap(problem):
    kinds = {o.kind for o in problem.scene.obstacles}
    assert {MESH, OCTREE, HALFSPACE} <= kinds and problem.scene.attached
    with warnings.catch_warnings():
        warnings.simplefilter("error", OpenMeshWarning)
        result = plan(problem, approx="inner", time=20.0, seed=1)
    assert result.found
    check = verify(problem, result.path)
    assert check.certified, check


# ---------------------------------------------------------------------------- README
def _readme_yaml_blocks() -> list[str]:
    import re

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = text[text.index("## File formats"):text.index("## Benchmarks")]
    return re.findall(r"```yaml\n(.*?)```", section, flags=re.S)


def test_readme_file_format_examples_load(tmp_path, panda):
    """Every YAML example of the README's File formats section loads as documented."""
    import shutil

    blocks = _readme_yaml_blocks()
    urdf = Path(__file__).parent / "data" / "urdf"
    for f in ("arm3.urdf", "arm3.srdf"):
        shutil.copy(urdf / f, tmp_path / f)
    shutil.copy(DATA / "box.stl", tmp_path / "part.stl")
    loaded = {"robot": 0, "scene": 0, "problem": 0}
    for k, block in enumerate(blocks):
        doc = yaml.safe_load(block)
        p = tmp_path / f"block{k}.yaml"
        p.write_text(block)
        if "type" in doc:
            load_robot(p)
            loaded["robot"] += 1
        elif "obstacles" in doc or "world" in doc:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", OpenMeshWarning)  # the README's part is a plate
                s = load_scene(p)
            if s.attached:
                fit_robot(panda, s)
            loaded["scene"] += 1
        else:
            assert "robot" in doc and "scene" in doc
            doc["robot"] = str(Path(__file__).resolve().parents[1] / "configs" / "robots" /
                               "planar_2r.yaml")
            doc["scene"] = str(Path(__file__).resolve().parents[1] / "configs" / "scenes" /
                               "seed_2r.yaml")
            p.write_text(yaml.safe_dump(doc))
            load_problem(p)
            loaded["problem"] += 1
    assert loaded == {"robot": 3, "scene": 2, "problem": 1}


def test_displacement_bounds_cover_the_attached_tool(problem):
    """joint_radii's rho for the tool bounds its sampled motion over a box of configurations
    (sampled_max_displacement: an independent forward-kinematics oracle)."""
    from cspace_ompl.bounds import joint_radii, sampled_max_displacement

    robot = problem.robot
    k = robot.geometry_names.index("tool")
    R = joint_radii(robot)
    assert np.all(R[k] > 0)  # every arm joint moves the tool
    rng = np.random.default_rng(4)
    for _ in range(5):
        centre = rng.uniform(robot.lower + 0.3, robot.upper - 0.3)
        half = np.full(robot.n, 0.3)
        worst = sampled_max_displacement(robot, centre, half, 200, rng)
        assert worst[k] <= float(R[k] @ half) + 1e-12
        assert worst[k] > 0.05 * float(R[k] @ half)  # the tool does move: not a vacuous check


def test_octomap_layout_agrees_with_the_octomap_library():
    """OctoMap's own C++ reader (inside python-fcl's OcTree) places our encoded leaves where
    leaves_to_voxels says they are: distances from spheres to an asymmetric set of leaves."""
    import fcl

    mid = 1 << (TREE_DEPTH - 1)
    leaves = [(mid + 3, mid, mid, TREE_DEPTH), (mid, mid + 5, mid + 1, TREE_DEPTH),
              (mid - 4, mid - 4, mid + 8, TREE_DEPTH - 2), (mid - 1, mid + 2, mid - 3, TREE_DEPTH)]
    res = 0.1
    V = leaves_to_voxels(leaves, res)
    data = encode_binary(leaves)
    tree = fcl.CollisionObject(fcl.OcTree(res, data=[b - 256 if b > 127 else b for b in data]),
                               fcl.Transform())
    rng = np.random.default_rng(6)
    for c in rng.uniform(-1.5, 1.5, (30, 3)):
        gap = np.maximum(np.abs(c[None, :] - V[:, :3]) - V[:, 3:4] / 2, 0.0)
        want = float(np.min(np.linalg.norm(gap, axis=1))) - 0.05
        if want < 1e-3:
            continue
        ball = fcl.CollisionObject(fcl.Sphere(0.05), fcl.Transform(c))
        got = fcl.distance(ball, tree, fcl.DistanceRequest(), fcl.DistanceResult())
        assert abs(got - want) < 1e-6, (c, got, want)

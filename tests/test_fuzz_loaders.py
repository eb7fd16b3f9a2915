"""Fuzzing the loaders: random YAML / JSON documents and random bytes never raise anything but a
CSpaceError (or load); so do map files (random bytes, a real map's bytes with bits flipped or cut
short, a real map's arrays replaced by random ones) and path files.

Documents are drawn both at random and shaped like each format (the known field names and
obstacle / primitive types, with values of every kind: NaN, inf, huge integers, booleans, strings
such as "false", nested lists and mappings), so that the fuzz reaches past the first field check.
``CSPACE_OMPL_FUZZ_EXAMPLES`` (default 30) sets the examples per test; a long hunt is
``CSPACE_OMPL_FUZZ_EXAMPLES=2000 pytest tests/test_fuzz_loaders.py``.
"""

from __future__ import annotations

import json
import os
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from cspace_ompl.errors import CSpaceError
from cspace_ompl.problem import load_mbm_problem, load_problem
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import load_scene

REPO = Path(__file__).resolve().parents[1]
ARM2 = str(REPO / "configs" / "robots" / "planar_2r.yaml")
ARM3 = str(REPO / "tests" / "data" / "urdf" / "arm3.urdf")
SETTINGS = settings(max_examples=int(os.environ.get("CSPACE_OMPL_FUZZ_EXAMPLES", "30")),
                    deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

WORDS = ["type", "links", "radius", "continuous", "limits", "self_collision", "bounds", "urdf",
         "srdf", "group", "joints", "fixed", "obstacles", "planar", "name", "size", "position",
         "rpy", "quat", "yaw", "min", "max", "length", "file", "scale", "world",
         "collision_objects", "octomap", "id", "pose", "primitives", "primitive_poses", "meshes",
         "mesh_poses", "planes", "plane_poses", "operation", "dimensions", "orientation",
         "vertices", "triangles", "vertex_indices", "coef", "robot_state",
         "attached_collision_objects", "link_name", "object", "touch_links",
         "allowed_collision_matrix", "entry_names", "entry_values", "enabled",
         "default_entry_names", "default_entry_values", "origin", "binary", "resolution", "data",
         "robot", "scene", "start", "goal", "backend", "clearance", "start_state", "joint_state",
         "goal_constraints", "joint_constraints", "joint_name", "link_padding", "x", "y", "z", "w"]
NAMES = ["planar_arm", "disk", "urdf", "box", "sphere", "cylinder", "capsule", "mesh", "cone",
         "false", "no", "ADD", "REMOVE", "APPEND", "MOVE", "OcTree", "panda_hand", "panda_joint1",
         "joint1", "coal", "fcl", "planar", "", " ", "\n", "\x00", "..", "/", ARM2, ARM3]

scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-(10 ** 30), 10 ** 30),
    st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0, 1, 2, 3, -1, 0.5, 1e308]),
    st.sampled_from(NAMES), st.text(max_size=12))
keys = st.one_of(st.sampled_from(WORDS), st.text(max_size=8), st.integers(-3, 3))
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=5), st.dictionaries(keys, inner, max_size=5)), max_leaves=25)


def _shaped(fields: list[str]):
    """A mapping over some of ``fields`` (and maybe a stray key) with random values."""
    return st.dictionaries(st.one_of(st.sampled_from(fields), keys), values, max_size=len(fields))


numbers3 = st.lists(st.one_of(st.floats(-2, 2), scalars), min_size=0, max_size=4)
pose = st.fixed_dictionaries({}, optional={"position": numbers3, "orientation": numbers3})
primitive = st.fixed_dictionaries({}, optional={
    "type": st.one_of(st.sampled_from(["box", "sphere", "cylinder", "cone", 1, 2, 3, 4]), scalars),
    "dimensions": numbers3})
mesh = st.fixed_dictionaries({}, optional={
    "vertices": st.lists(numbers3, max_size=5), "triangles": st.lists(st.one_of(
        st.lists(st.integers(-1, 5), max_size=4), st.fixed_dictionaries(
            {"vertex_indices": st.lists(st.integers(-1, 5), max_size=4)})), max_size=4)})
collision_object = st.fixed_dictionaries({"id": st.one_of(st.sampled_from(["a", "b"]), scalars)},
                                         optional={
    "pose": pose, "primitives": st.lists(primitive, max_size=3),
    "primitive_poses": st.lists(pose, max_size=3), "meshes": st.lists(mesh, max_size=2),
    "mesh_poses": st.lists(pose, max_size=2),
    "planes": st.lists(st.fixed_dictionaries({"coef": numbers3}), max_size=2),
    "plane_poses": st.lists(pose, max_size=2),
    "operation": st.one_of(st.sampled_from(["ADD", "REMOVE", "APPEND", "MOVE", 0, 1, 2, 3]), scalars)})
octomap = st.fixed_dictionaries({"octomap": st.fixed_dictionaries({}, optional={
    "binary": st.one_of(st.booleans(), scalars), "id": st.sampled_from(["OcTree", "ColorOcTree", "x"]),
    "resolution": st.one_of(st.floats(0.01, 1), scalars),
    "data": st.one_of(st.lists(st.integers(-128, 127), max_size=60), scalars)})},
    optional={"origin": pose})
moveit_scene = st.fixed_dictionaries(
    {"world": st.fixed_dictionaries({}, optional={
        "collision_objects": st.lists(collision_object, max_size=4), "octomap": octomap})},
    optional={
        "robot_state": st.fixed_dictionaries({}, optional={
            "attached_collision_objects": st.lists(st.fixed_dictionaries({}, optional={
                "link_name": st.sampled_from(["joint1", "link1", "x"]), "object": collision_object,
                "touch_links": values}), max_size=2)}),
        "allowed_collision_matrix": _shaped(["entry_names", "entry_values", "default_entry_names",
                                             "default_entry_values"]),
        "is_diff": values})
obstacle = st.fixed_dictionaries(
    {"type": st.one_of(st.sampled_from(["box", "sphere", "cylinder", "capsule", "mesh"]), scalars)},
    optional={k: st.one_of(numbers3, scalars) for k in ("size", "position", "rpy", "quat", "min",
                                                       "max", "radius", "length", "yaw", "scale")})
our_scene = st.fixed_dictionaries({"obstacles": st.lists(obstacle, max_size=4)},
                                  optional={"planar": values})
robot_doc = st.one_of(
    st.fixed_dictionaries({"type": st.sampled_from(["planar_arm", "disk", "urdf"])}, optional={
        "links": st.lists(st.one_of(st.floats(0.1, 2), scalars), max_size=3),
        "radius": st.one_of(st.floats(0, 1), scalars), "continuous": values, "limits": values,
        "bounds": values, "self_collision": values, "urdf": st.sampled_from([ARM3, "x.urdf", 3]),
        "srdf": values, "group": values, "joints": values, "fixed": values}),
    _shaped(WORDS[:12]))
problem_doc = st.fixed_dictionaries(
    {"robot": st.one_of(st.sampled_from([ARM2, ARM3]), scalars),
     "scene": st.sampled_from(["scene.yaml", "missing.yaml", "scene.scene"])},
    optional={k: values for k in ("joints", "fixed", "self_collision", "start", "goal", "backend",
                                  "clearance", "srdf", "group")})
request_doc = st.fixed_dictionaries({}, optional={
    "start_state": st.fixed_dictionaries({}, optional={"joint_state": st.fixed_dictionaries(
        {}, optional={"name": st.lists(st.sampled_from(
            [f"panda_joint{i}" for i in range(1, 8)]), max_size=8), "position": values})}),
    "goal_constraints": st.lists(st.fixed_dictionaries({}, optional={
        "joint_constraints": st.lists(st.fixed_dictionaries({}, optional={
            "joint_name": st.sampled_from([f"panda_joint{i}" for i in range(1, 8)]),
            "position": scalars}), max_size=8)}), max_size=2)})
any_doc = st.one_of(values, st.dictionaries(keys, values, max_size=6))


def _encode(doc, as_json: bool) -> bytes:
    if as_json:
        return json.dumps(doc, default=str).encode()
    return yaml.safe_dump(doc, allow_unicode=True).encode()


def _load(loader, path: Path, panda=None) -> None:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if loader == "robot":
                load_robot(path)
            elif loader == "scene":
                load_scene(path)
            elif loader == "problem":
                load_problem(path)
            else:
                load_mbm_problem(path, robot=panda)
    except CSpaceError:
        pass


def _run(loader: str, name: str, content: bytes, extra: dict[str, bytes] | None = None,
         panda=None) -> None:
    with tempfile.TemporaryDirectory() as d:
        root = Path(d)
        for rel, data in (extra or {}).items():
            (root / rel).write_bytes(data)
        (root / name).write_bytes(content)
        _load(loader, root / name, panda)


@SETTINGS
@given(doc=st.one_of(robot_doc, any_doc), as_json=st.booleans())
def test_robot_yaml_documents(doc, as_json):
    _run("robot", "robot.yaml", _encode(doc, as_json))


@SETTINGS
@given(doc=st.one_of(our_scene, moveit_scene, any_doc), as_json=st.booleans())
def test_scene_yaml_documents(doc, as_json):
    _run("scene", "scene.yaml", _encode(doc, as_json))


@SETTINGS
@given(text=st.one_of(st.text(max_size=200), st.lists(st.one_of(
    st.sampled_from(["*", "* a", ".", "box", "sphere", "cylinder", "plane", "mesh", "cone", "1",
                     "2", "0", "0 0 0", "0 0 0 1", "1 1 1", "nan", "-1", "3 1", "0 1 2"]),
    st.text(max_size=10)), max_size=30).map(lambda ls: "name\n" + "\n".join(ls))))
def test_scene_text_files(text):
    _run("scene", "scene.scene", text.encode("utf-8", "surrogatepass"))


@SETTINGS
@given(doc=st.one_of(problem_doc, any_doc), scene=st.one_of(our_scene, moveit_scene),
       as_json=st.booleans())
def test_problem_documents(doc, scene, as_json):
    _run("problem", "prob.yaml", _encode(doc, as_json),
         {"scene.yaml": _encode(scene, False), "scene.scene": b"name\n.\n"})


@SETTINGS
@given(doc=st.one_of(request_doc, any_doc), scene=st.one_of(moveit_scene, any_doc))
def test_mbm_request_documents(panda, doc, scene):
    _run("mbm", "request0001.yaml", _encode(doc, False), {"scene0001.yaml": _encode(scene, False)},
         panda)


@SETTINGS
@given(data=st.binary(max_size=300), loader=st.sampled_from(["robot", "scene", "problem", "mbm"]),
       dot_scene=st.booleans())
def test_random_bytes(panda, data, loader, dot_scene):
    name = {"robot": "robot.yaml", "scene": "scene.scene" if dot_scene else "scene.yaml",
            "problem": "prob.yaml", "mbm": "request0001.yaml"}[loader]
    _run(loader, name, data, {"scene0001.yaml": data}, panda)


# ------------------------------------------------------------------------------ map and path files
SEED_PROBLEM = str(REPO / "configs" / "problems" / "seed_2r.yaml")


@pytest.fixture(scope="module")
def seed_problem():
    return load_problem(SEED_PROBLEM)


@pytest.fixture(scope="module")
def real_maps(tmp_path_factory, seed_problem):
    """The arrays of a small grid, cell tree and sample covering of seed_2r, as saved."""
    from cspace_ompl.maps.build import build_map
    from cspace_ompl.maps.io import problem_provenance, save_map

    out = {}
    d = tmp_path_factory.mktemp("maps")
    for kind, params in (("grid", {"resolution": 8}), ("tree", {"budget": 60}),
                         ("covering", {"samples": 40})):
        m = build_map(seed_problem.robot, seed_problem.scene, method=kind, progress=False,
                      **params)
        path = save_map(m, d / f"{kind}.npz", dict(m.provenance, **problem_provenance(seed_problem)))
        with np.load(path, allow_pickle=False) as z:
            out[kind] = ({k: z[k] for k in z.files}, path.read_bytes())
    return out


def _load_map_file(path: Path, problem) -> None:
    from cspace_ompl.maps.io import load_map

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            load_map(path, problem=problem)
    except CSpaceError:
        pass


def _write_and_load_map(data: bytes, problem) -> None:
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "m.npz"
        p.write_bytes(data)
        _load_map_file(p, problem)


@SETTINGS
@given(data=st.binary(max_size=2000))
def test_map_files_of_random_bytes(seed_problem, data):
    _write_and_load_map(data, seed_problem)


@SETTINGS
@given(kind=st.sampled_from(["grid", "tree", "covering"]),
       flips=st.lists(st.tuples(st.floats(0, 1, exclude_max=True), st.integers(0, 7)),
                      min_size=1, max_size=8),
       cut=st.one_of(st.none(), st.floats(0, 1)))
def test_map_files_with_flipped_bits_or_cut_short(seed_problem, real_maps, kind, flips, cut):
    data = bytearray(real_maps[kind][1])
    for where, bit in flips:
        data[int(where * len(data))] ^= 1 << bit
    if cut is not None:
        data = data[:int(cut * len(data))]
    _write_and_load_map(bytes(data), seed_problem)


_dtypes = st.sampled_from([np.int64, np.float64, np.uint8, np.bool_, np.int8, "<U12"])
_random_arrays = st.one_of(
    hnp.arrays(_dtypes, hnp.array_shapes(min_dims=0, max_dims=2, min_side=0, max_side=5)),
    st.sampled_from(["grid", "tree", "covering", "samples", "link", "planar", "x", "{}",
                     '{"complete": true}']).map(np.array),
    st.integers(-(2 ** 62), 2 ** 62).map(lambda v: np.array(v, dtype=np.int64)),
    st.floats(allow_nan=True, allow_infinity=True).map(np.array),
    st.lists(st.integers(-5, 10 ** 9), min_size=1, max_size=3).map(
        lambda v: np.array(v, dtype=np.int64)))


@SETTINGS
@given(kind=st.sampled_from(["grid", "tree", "covering"]), data=st.data())
def test_map_files_with_random_arrays(seed_problem, real_maps, kind, data):
    """A real map's arrays with some removed and some replaced by random ones (any dtype,
    shape, value): refused with a CSpaceError, or loaded."""
    arrays = dict(real_maps[kind][0])
    names = sorted(arrays)
    for name in data.draw(st.lists(st.sampled_from(names), max_size=3, unique=True)):
        del arrays[name]
    for name in data.draw(st.lists(st.sampled_from(names + ["extra"]), max_size=4, unique=True)):
        arrays[name] = data.draw(_random_arrays)
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "m.npz"
        np.savez(p, **arrays)
        _load_map_file(p, seed_problem)


path_doc = st.fixed_dictionaries({}, optional={
    "joint_names": st.one_of(st.just(["joint1", "joint2"]), values),
    "waypoints": st.one_of(st.lists(st.lists(st.one_of(st.floats(-4, 4), scalars), max_size=3),
                                    max_size=4), values),
    "format": values, "version": values, "problem": values})


@SETTINGS
@given(doc=st.one_of(path_doc, any_doc))
def test_path_file_documents(seed_problem, doc):
    from cspace_ompl.planning import load_path, verify

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "p.json"
        p.write_text(json.dumps(doc, default=str))
        try:
            _, waypoints, _ = load_path(p, problem=seed_problem)
            verify(seed_problem, waypoints)
        except CSpaceError:
            pass


@SETTINGS
@given(data=st.binary(max_size=300))
def test_path_files_of_random_bytes(seed_problem, data):
    from cspace_ompl.planning import load_path

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "p.json"
        p.write_bytes(data)
        try:
            load_path(p, problem=seed_problem)
        except CSpaceError:
            pass

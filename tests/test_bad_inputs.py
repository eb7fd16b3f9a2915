"""No traceback on bad input: every class of bad robot, scene, problem and MotionBenchMaker file
raises a ConfigError naming the file and the field, through the API and through the CLI (exit
code 2, one ``error:`` line on stderr).

Each case writes a small set of files: a problem that is fine except for one fault, in the
problem itself or in a file it names. ``CASES`` lists them by class (the issue's list): files that
are not UTF-8 text, empty files, directories, YAML that is not a mapping, malformed values
(limits, booleans written as strings, duplicate joints, unknown keys, quaternions that cannot be
normalised, NaN and inf, wrong lengths), faults reported by the parsers underneath (URDF, SRDF,
mesh files, YAML), and huge values (the message stays short).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import pytest

from cspace_ompl.cli import main
from cspace_ompl.errors import ConfigError, CSpaceError
from cspace_ompl.problem import load_mbm_problem, load_problem
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import load_scene

REPO = Path(__file__).resolve().parents[1]
ARM2 = REPO / "configs" / "robots" / "planar_2r.yaml"
ARM3_URDF = REPO / "tests" / "data" / "urdf" / "arm3.urdf"
GOOD_SCENE = "obstacles:\n  - {type: box, min: [0.6, -0.2], max: [1.0, 0.1]}\n"
GOOD_SCENE_3D = "obstacles:\n  - {type: sphere, radius: 0.05, position: [0.5, 0.5, 0.5]}\n"
GOOD_PROBLEM = f"robot: {ARM2}\nscene: scene.yaml\nstart: [2.4, 0.3]\ngoal: [-0.7, -0.5]\n"
BIG = "x" * 2_000_000


@dataclass
class Case:
    """A bad input: files to write, which loader reads which file, the file and field named."""

    files: dict[str, str | bytes]
    loader: str  # robot | scene | problem | mbm
    target: str  # the file handed to the loader (and, for the CLI, the problem file)
    bad: str  # the file the message must name
    field: str  # the field the message must name ("" for the whole file)
    why: str = ""  # words the message must hold
    cli: str | None = None  # problem file for the CLI (default: target, or a problem naming it)


def _robot(files, field, why="", bad="robot.yaml") -> Case:
    files = {"scene.yaml": GOOD_SCENE, "prob.yaml": "robot: robot.yaml\nscene: scene.yaml\n", **files}
    return Case(files, "robot", bad, bad, field, why, cli="prob.yaml")


def _scene(files, field, why="", bad="scene.yaml") -> Case:
    files = {"prob.yaml": f"robot: {ARM2}\nscene: {bad}\n", **files}
    return Case(files, "scene", bad, bad, field, why, cli="prob.yaml")


def _problem(text, field, why="", files=None, bad="prob.yaml") -> Case:
    return Case({"scene.yaml": GOOD_SCENE, "prob.yaml": text, **(files or {})}, "problem",
                "prob.yaml", bad, field, why)


def _mbm(request, field, why="", scene=None, bad="request0001.yaml") -> Case:
    files = {"request0001.yaml": request,
             "scene0001.yaml": scene if scene is not None else "world: {collision_objects: []}\n"}
    return Case(files, "mbm", "request0001.yaml", bad, field, why)


GOOD_REQUEST = """start_state:
  joint_state:
    name: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
    position: [0, -0.785, 0, -2.356, 0, 1.571, 0.785]
goal_constraints:
  - joint_constraints:
""" + "".join(f"      - {{joint_name: panda_joint{i}, position: 0.1}}\n" for i in range(1, 8))

UTF16 = "type: disk\nradius: 0.2\n".encode("utf-16")
BINARY = bytes(range(256)) * 4
LATIN1 = "type: disk  # caf\xe9\nradius: 0.2\n".encode("latin-1")

CASES: dict[str, dict[str, Case]] = {
    "not_utf8": {
        "robot_utf16": _robot({"robot.yaml": UTF16}, "", "UTF-16"),
        "robot_binary": _robot({"robot.yaml": BINARY}, "", "binary"),
        "robot_latin1": _robot({"robot.yaml": LATIN1}, "", "not UTF-8"),
        "scene_binary": _scene({"scene.yaml": BINARY}, "", "binary"),
        "scene_latin1": _scene({"scene.yaml": GOOD_SCENE.encode() + b"# \xff\xfe\n"}, "", "UTF-8"),
        "dot_scene_utf16": _scene({"s.scene": "name\n.\n".encode("utf-16")}, "", "UTF-16",
                                  bad="s.scene"),
        "problem_utf16": _problem(GOOD_PROBLEM.encode("utf-16"), "", "UTF-16"),
        "srdf_latin1": _problem(f"robot: {ARM3_URDF}\nscene: s3.yaml\nsrdf: bad.srdf\n", "",
                                "not UTF-8", files={"s3.yaml": GOOD_SCENE_3D,
                                                    "bad.srdf": b"<robot name='\xe9'/>"},
                                bad="bad.srdf"),
        "request_binary": _mbm(BINARY, "", "binary"),
    },
    "empty": {
        "robot": _robot({"robot.yaml": ""}, "", "empty file"),
        "scene": _scene({"scene.yaml": "# only a comment\n"}, "", "empty file"),
        "dot_scene": _scene({"s.scene": ""}, "", "empty file", bad="s.scene"),
        "problem": _problem("", "", "empty file"),
        "request": _mbm("", "", "empty file"),
    },
    "directory": {
        "robot": _robot({"robot.yaml/x": ""}, "", "is a directory"),
        "scene": _scene({"scene.yaml/x": ""}, "", "is a directory"),
        "problem": Case({"prob.yaml/x": ""}, "problem", "prob.yaml", "prob.yaml", "",
                        "is a directory"),
        "srdf": _problem(f"robot: {ARM3_URDF}\nscene: s3.yaml\nsrdf: d.srdf\n", "srdf",
                         "is a directory", files={"s3.yaml": GOOD_SCENE_3D, "d.srdf/x": ""}),
    },
    "not_a_mapping": {
        "robot_list": _robot({"robot.yaml": "- type: disk\n"}, "", "mapping"),
        "scene_scalar": _scene({"scene.yaml": "42\n"}, "", "mapping"),
        "problem_string": _problem("just words\n", "", "mapping"),
        "request_list": _mbm("[1, 2]\n", "", "mapping"),
    },
    "malformed_value": {
        "limits_not_pairs": _robot({"robot.yaml": "type: planar_arm\nlinks: [1, 1]\nlimits: [1, 2]\n"},
                                   "limits[0]", "2 numbers"),
        "limits_wrong_count": _robot({"robot.yaml": "type: planar_arm\nlinks: [1, 1]\n"
                                      "limits: [[-1, 1]]\n"}, "limits", "expected 2 pairs"),
        "bool_string_false": _robot({"robot.yaml": "type: planar_arm\nlinks: [1]\n"
                                     "continuous: 'false'\n"}, "continuous", "without quotes"),
        "bool_string_no": _problem(GOOD_PROBLEM + "self_collision: 'no'\n", "self_collision",
                                   "true or false"),
        "bool_planar": _scene({"scene.yaml": GOOD_SCENE + "planar: 'false'\n"}, "planar",
                              "true or false"),
        "duplicate_joints": _problem(GOOD_PROBLEM + "joints: [joint1, joint1]\n", "joints[1]",
                                     "listed twice"),
        "unknown_robot_key": _robot({"robot.yaml": "type: disk\nradius: 0.2\n"
                                     "bounds: [[0, 1], [0, 1]]\ncolour: red\n"}, "colour",
                                    "unknown field"),
        "quat_overflow": _scene({"scene.yaml": "obstacles:\n  - {type: box, size: [1, 1, 1], "
                                 "position: [0, 0, 0], quat: [1.0e+200, 1.0e+200, 0, 0]}\n"},
                                "obstacles[0].quat", "overflows"),
        "quat_zero": _scene({"scene.yaml": "world:\n  collision_objects:\n  - id: a\n"
                             "    primitives: [{type: box, dimensions: [1, 1, 1]}]\n"
                             "    primitive_poses: [{position: [0, 0, 0], orientation: [0, 0, 0, 0]}]\n"},
                            "world.collision_objects[0].primitive_poses[0].orientation",
                            "normalise"),
        "quat_nan": _scene({"scene.yaml": "obstacles:\n  - {type: box, size: [1, 1, 1], "
                            "position: [0, 0, 0], quat: [.nan, 0, 0, 1]}\n"}, "obstacles[0].quat[0]",
                           "finite"),
        "quat_inf": _scene({"s.scene": "n\n* a\n1\nbox\n1 1 1\n0 0 0\n0 0 inf 1\n0 0 0 0\n.\n"},
                           "line 7", "finite", bad="s.scene"),
        "nan_start": _problem(f"robot: {ARM2}\nscene: scene.yaml\nstart: [.nan, 0]\n", "start[0]",
                              "finite"),
        "inf_radius": _robot({"robot.yaml": "type: disk\nradius: .inf\nbounds: [[0, 1], [0, 1]]\n"},
                             "radius", "finite"),
        "overflowing_box": _scene({"scene.yaml": "obstacles:\n  - {type: box, min: [-1.0e+308, 0, 0], "
                                   "max: [1.0e+308, 1, 1]}\n"}, "obstacles[0]", "overflows"),
        "bounds_length": _robot({"robot.yaml": "type: disk\nradius: 0.2\nbounds: [[0, 1]]\n"},
                                "bounds", "[[xmin, xmax], [ymin, ymax]]"),
        "moveit_dims_length": _scene({"scene.yaml": "world:\n  collision_objects:\n  - id: a\n"
                                      "    primitives: [{type: box, dimensions: [1, 1]}]\n"
                                      "    primitive_poses: [{position: [0, 0, 0]}]\n"},
                                     "world.collision_objects[0].primitives[0].dimensions",
                                     "expected 3 numbers"),
        "start_length": _problem(f"robot: {ARM2}\nscene: scene.yaml\nstart: [0.1]\n", "start",
                                 "1 values"),
        "acm_string_bool": _scene({"scene.yaml": "world: {collision_objects: []}\n"
                                   "allowed_collision_matrix:\n  entry_names: [a]\n"
                                   "  entry_values: [{enabled: ['true']}]\n"},
                                  "allowed_collision_matrix.entry_values[0].enabled[0]",
                                  "true or false"),
        "octomap_bad_byte": _scene({"scene.yaml": "world:\n  octomap:\n    octomap: {binary: true, "
                                    "id: OcTree, resolution: 0.05, data: [0, 300]}\n"},
                                   "world.octomap.octomap.data[1]", "byte"),
        "duplicate_yaml_key": _robot({"robot.yaml": "type: disk\nradius: 0.2\nradius: 0.3\n"},
                                     "line 3", "duplicate key"),
        "bad_timestamp": _robot({"robot.yaml": "type: disk\nradius: 2020-13-45\n"}, "",
                                "malformed YAML"),
        "request_position": _mbm(GOOD_REQUEST.replace("position: 0.1}", "position: abc}", 1),
                                 "goal_constraints[0].joint_constraints[0].position", "finite"),
        "request_duplicate_joint": _mbm(GOOD_REQUEST.replace("panda_joint2, position", "panda_joint1, "
                                                             "position"),
                                        "goal_constraints[0].joint_constraints[1].joint_name",
                                        "constrained twice"),
    },
    "parser_message": {
        "urdf": _problem("robot: bad.urdf\nscene: s3.yaml\n", "", "does not specify limits",
                         bad="bad.urdf",
                         files={"s3.yaml": GOOD_SCENE_3D, "bad.urdf": "<robot name='x'><link "
                                "name='a'/><joint name='j' type='revolute'><parent link='a'/>"
                                "<child link='b'/></joint></robot>"}),
        "srdf_xml": _problem(f"robot: {ARM3_URDF}\nscene: s3.yaml\nsrdf: bad.srdf\n", "line 1",
                             "malformed XML", files={"s3.yaml": GOOD_SCENE_3D,
                                                     "bad.srdf": "<robot><group name='a'></robot>"},
                             bad="bad.srdf"),
        "srdf_group": _problem(f"robot: {ARM3_URDF}\nscene: s3.yaml\nsrdf: {ARM3_URDF.with_suffix('.srdf')}"
                               "\ngroup: elbow\n", "group", "valid: arm, shoulder",
                               files={"s3.yaml": GOOD_SCENE_3D}),
        "stl": _scene({"scene.yaml": "obstacles:\n  - {type: mesh, file: bad.stl, position: [0, 0, 0]}\n",
                       "bad.stl": bytes(range(200))}, "obstacles[0].file", "cannot read mesh file"),
        "yaml_syntax": _scene({"scene.yaml": "obstacles: [{type: box, size: [1, 1\n"}, "line 2",
                              "malformed YAML"),
    },
    "huge_value": {
        "robot_type": _robot({"robot.yaml": f"type: {BIG}\n"}, "type", "unknown robot type"),
        "scene_name": _scene({"scene.yaml": f"obstacles:\n  - {{type: sphere, radius: 1, "
                              f"position: [0, 0, 0], colour: {BIG}}}\n"}, "obstacles[0].colour",
                             "not a field"),
        "problem_backend": _problem(GOOD_PROBLEM + f"backend: {BIG}\n", "backend",
                                    "unknown backend"),
    },
}

ALL = [(cls, name) for cls, cases in CASES.items() for name in cases]
PANDA: dict = {}


def _setup(tmp_path: Path, case: Case) -> None:
    for rel, content in case.files.items():
        p = tmp_path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        if rel.endswith("/x"):  # a directory standing where a file should be
            continue
        if isinstance(content, bytes):
            p.write_bytes(content)
        else:
            p.write_text(content)


def _loader(case: Case) -> Callable[[Path], object]:
    if case.loader == "robot":
        return load_robot
    if case.loader == "scene":
        return load_scene
    if case.loader == "problem":
        return load_problem
    if "robot" not in PANDA:
        PANDA["robot"] = load_robot("panda_collision")
    return lambda p: load_mbm_problem(p, robot=PANDA["robot"])


def _named(msg: str, tmp_path: Path, case: Case) -> bool:
    where = f"{tmp_path / case.bad}: {case.field}:" if case.field else f"{tmp_path / case.bad}:"
    return msg.startswith(where) or (case.field and where[:-1] in msg)


@pytest.mark.parametrize("cls, name", ALL, ids=[f"{c}-{n}" for c, n in ALL])
def test_api_raises_config_error_naming_file_and_field(tmp_path, cls, name):
    case = CASES[cls][name]
    _setup(tmp_path, case)
    with pytest.raises(CSpaceError) as ei:
        _loader(case)(tmp_path / case.target)
    err = ei.value
    assert isinstance(err, ConfigError), repr(err)
    msg = str(err)
    assert _named(msg, tmp_path, case), msg[:300]
    assert case.why in msg, msg[:300]
    assert "\n" not in msg and len(msg) < 1300 + len(str(tmp_path / case.bad))


#: One case per class through the CLI (the API test covers every case).
CLI_CASES = [(cls, name) for cls, cases in CASES.items() for name in cases
             if not name.startswith("request") or name == "request_binary"]


@pytest.mark.parametrize("cls, name", CLI_CASES, ids=[f"{c}-{n}" for c, n in CLI_CASES])
def test_cli_check_prints_one_error_line_and_exits_2(tmp_path, capfd, cls, name):
    case = CASES[cls][name]
    _setup(tmp_path, case)
    capfd.readouterr()
    code = main(["check", str(tmp_path / (case.cli or case.target))])
    out, err = capfd.readouterr()
    lines = err.splitlines()
    assert code == 2, (out, err[:500])
    assert len(lines) == 1 and lines[0].startswith("error: "), err[:500]
    assert _named(lines[0][len("error: "):], tmp_path, case), lines[0][:300]
    assert len(lines[0]) < 1310 + len(str(tmp_path / case.bad))

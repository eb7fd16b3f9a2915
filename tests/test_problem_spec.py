"""ProblemSpec: a problem's files travel as bytes and rebuild the same robot and scene elsewhere.

Each case copies a problem and the files it refers to into a private folder, takes its spec,
deletes the copy, and loads the spec: the rebuilt robot and scene must hash as the originals (so
nothing was read from the deleted paths), for every kind of problem: our YAML with a robot YAML,
with a URDF robot (and its SRDF), a MotionBenchMaker request with its scene, and a MoveIt scene
with a mesh file.
"""

from __future__ import annotations

import pickle
import shutil
from pathlib import Path

import pytest

from cspace_ompl.errors import ConfigError
from cspace_ompl.problem import load_problem
from cspace_ompl.problem_spec import ProblemSpec

ROOT = Path(__file__).resolve().parents[1]
MBM = Path("/work/shared/mbm/panda/box_panda")


def _copy(tmp: Path, files: dict[str, Path]) -> Path:
    for rel, src in files.items():
        (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(src, tmp / rel)
    return tmp


def _round_trip(path: Path, copy: Path, robot: str | None = None) -> ProblemSpec:
    """Spec of ``path``; the copy is deleted before the spec is loaded in a fresh folder."""
    original = load_problem(path, robot=robot)
    hashes = original.robot.content_hash(), original.scene.content_hash()
    spec = ProblemSpec.from_file(path, robot=robot)
    shutil.rmtree(copy)
    shutil.rmtree(spec.folder(), ignore_errors=True)
    spec = pickle.loads(pickle.dumps(spec))  # what a task carries
    rebuilt = spec.load(*hashes)
    assert (rebuilt.robot.content_hash(), rebuilt.scene.content_hash()) == hashes
    assert rebuilt.robot.joint_names == original.robot.joint_names
    assert not str(rebuilt.source).startswith(str(copy))
    return spec


CFG, MOVEIT = ROOT / "configs", ROOT / "tests/data/moveit"

#: (files copied: place -> source, the problem file among them): our YAML with a robot YAML, a
#: MotionBenchMaker request with its scene (its robot, an installed one, travels by name), a
#: MoveIt scene with a mesh file.
CASES = {
    "robot_yaml": ({"problems/p.yaml": CFG / "problems/three_link.yaml",
                    "robots/planar_3r.yaml": CFG / "robots/planar_3r.yaml",
                    "scenes/three_link.yaml": CFG / "scenes/three_link.yaml"}, "problems/p.yaml"),
    "mbm": ({"request0003.yaml": MBM / "request0003.yaml",
             "scene0003.yaml": MBM / "scene0003.yaml"}, "request0003.yaml"),
    "moveit_mesh": ({"problem.yaml": MOVEIT / "panda_moveit.yaml",
                     "panda_scene.yaml": MOVEIT / "panda_scene.yaml",
                     "box.stl": MOVEIT / "box.stl"}, "problem.yaml"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_problem_files_travel(tmp_path, case):
    files, entry = CASES[case]
    if not all(src.is_file() for src in files.values()):
        pytest.skip("MotionBenchMaker problems not available")
    copy = _copy(tmp_path / "c", files)
    spec = _round_trip(copy / entry, copy)
    assert spec.entry == entry and spec.robot is None
    assert [f for f, _ in spec.files] == sorted(files)


def test_urdf_robot_with_srdf_given_as_the_robot_argument(tmp_path, monkeypatch):
    data = ROOT / "tests/data/urdf"
    copy = _copy(tmp_path / "c", {"robot/arm3.yaml": data / "arm3.yaml",
                                  "robot/arm3.urdf": data / "arm3.urdf",
                                  "robot/arm3.srdf": data / "arm3.srdf",
                                  "scene.yaml": ROOT / "configs/scenes/seed_2r.yaml"})
    (copy / "p.yaml").write_text("robot: panda_collision\nscene: scene.yaml\n")
    monkeypatch.chdir(copy)
    spec = _round_trip(copy / "p.yaml", copy, robot="robot/arm3.yaml")
    assert spec.robot == "robot/arm3.yaml"
    assert {f for f, _ in spec.files} == {"p.yaml", "scene.yaml", "robot/arm3.yaml",
                                          "robot/arm3.urdf", "robot/arm3.srdf"}


def test_a_rebuilt_problem_with_other_hashes_is_refused():
    spec = ProblemSpec.from_file(ROOT / "configs/problems/three_link.yaml")
    assert spec.load().robot.name == "planar_3r"
    with pytest.raises(ConfigError, match="robot hashes"):
        spec.load(robot_hash="0" * 16)


def test_digest_covers_the_contents():
    spec = ProblemSpec.from_file(ROOT / "configs/problems/three_link.yaml")
    (rel, data), *rest = spec.files
    changed = ProblemSpec(spec.entry, ((rel, data + b"\n# edited\n"), *rest), spec.robot)
    assert changed.digest != spec.digest and changed.folder() != spec.folder()
    assert ProblemSpec(spec.entry, spec.files, spec.robot).digest == spec.digest

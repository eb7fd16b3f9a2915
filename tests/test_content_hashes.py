"""Content hashes of the shipped inputs never change: maps (tests/data/legacy_maps, users' caches)
are matched by them.

The values were computed before the loaders learnt MoveIt meshes, planes, octomaps, attached
objects and allowed-collision matrices, and before rotations moved to Pinocchio; a loader change
that alters one of them silently orphans every map built for that input. One change was made on
purpose: robots with triangle meshes (the UR5 here) hash that their certificates use the meshes'
convex hulls (Robot.solid_geometry), so that maps certified from the mesh surfaces, which could
call a configuration FREE with an obstacle inside a link, are not reused.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from cspace_ompl.problem import load_problem
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import load_scene

REPO = Path(__file__).resolve().parents[1]
PROBLEMS = REPO / "configs" / "problems"
MBM = Path("/work/shared/mbm/panda")

#: problem file -> (Robot.content_hash(), Scene.content_hash())
PROBLEM_HASHES = {
    "disk_maze.yaml": ("2decf19ce1c39b09", "d68bc9f67e5fadee"),
    "enclosed_2r.yaml": ("417ed4537de57d61", "a9bd7e409b558b84"),
    "narrow_2r.yaml": ("417ed4537de57d61", "17e166de878ef5ea"),
    "panda_table_shelf.yaml": ("291b1f87c8be2685", "4dc24dd197211d3a"),
    "seed_2r.yaml": ("417ed4537de57d61", "d1f14349f899f704"),
    "three_link.yaml": ("4226b5ca543d5000", "35a2dd37024ab3ac"),
    "ur5_shelf.yaml": ("c9d05932df0c9a52", "7b41e5eed0b88ad9"),  # was f5dc95a2a6bd1601
}

#: robot spec -> Robot.content_hash()
ROBOT_HASHES = {
    "configs/robots/disk.yaml": "2decf19ce1c39b09",
    "configs/robots/planar_2r.yaml": "417ed4537de57d61",
    "configs/robots/planar_3r.yaml": "4226b5ca543d5000",
    "panda_collision": "291b1f87c8be2685",
    "ur5": "3e7c23d07d44e061",  # was bc8305767273bf6d (meshes as hulls)
}

#: MotionBenchMaker scene (read from /work/shared, never copied) -> Scene.content_hash()
MBM_SCENE_HASHES = {
    "table_pick_panda/scene0001.yaml": "46eb3c8f492b909d",
    "bookshelf_small_panda/scene0007.yaml": "f31996530541d4a0",
    "box_panda/scene0042.yaml": "bd2ea7e87ea14b72",
}


@pytest.mark.parametrize("name", sorted(PROBLEM_HASHES))
def test_problem_hashes_are_pinned(name):
    p = load_problem(PROBLEMS / name)
    assert (p.robot.content_hash(), p.scene.content_hash()) == PROBLEM_HASHES[name]


@pytest.mark.parametrize("spec", sorted(ROBOT_HASHES))
def test_robot_hashes_are_pinned(spec):
    path = REPO / spec
    assert load_robot(path if path.exists() else spec).content_hash() == ROBOT_HASHES[spec]


@pytest.mark.parametrize("name", sorted(MBM_SCENE_HASHES))
def test_mbm_scene_hashes_are_pinned(name):
    if not (MBM / name).is_file():
        pytest.skip("MotionBenchMaker data not found (/work/shared/mbm)")
    assert load_scene(MBM / name).content_hash() == MBM_SCENE_HASHES[name]


def test_the_remembered_robot_hash_follows_its_inputs():
    """Robot.content_hash remembers its last answer, compared against its inputs: a second call
    gives the pinned hash, and a change of q_fixed (in place), of the self pairs, of the source
    or of the geometry model (a replaced one) gives the hash a new robot with them gets."""
    import dataclasses

    import numpy as np
    import pinocchio as pin

    robot = load_robot(REPO / "configs/robots/planar_3r.yaml")
    pinned = ROBOT_HASHES["configs/robots/planar_3r.yaml"]
    assert robot.content_hash() == robot.content_hash() == pinned
    fresh = dataclasses.replace(robot, q_fixed=robot.q_fixed.copy(), _hash=None)
    robot.q_fixed[...] = robot.q_fixed + 0.25
    fresh.q_fixed[...] = robot.q_fixed
    assert robot.content_hash() == fresh.content_hash() != pinned
    robot.q_fixed[...] = robot.q_fixed - 0.25
    assert robot.content_hash() == pinned
    robot.self_pairs = ((0, 2),)
    assert robot.content_hash() not in (pinned, fresh.content_hash())
    robot.self_pairs = fresh.self_pairs
    robot.source_hash = "another"
    other = robot.content_hash()
    assert other != pinned
    robot.source_hash = fresh.source_hash
    robot.geom_model = pin.GeometryModel(robot.geom_model)
    assert robot.content_hash() == pinned and np.isfinite(robot.q_fixed).all()

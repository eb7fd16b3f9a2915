"""A problem's definition as data, so that another process or machine can rebuild it.

Robots, scenes and distance backends hold Pinocchio and coal objects that do not pickle, and the
paths of a problem's files exist only where it was read. A :class:`ProblemSpec` carries instead
the *bytes* of every file the problem is read from, at their places relative to each other:

* the problem file (our problem YAML, or a MotionBenchMaker ``requestNNNN.yaml``);
* a MotionBenchMaker request's ``sceneNNNN.yaml``; our problem's ``robot`` (a robot YAML or a
  URDF; an example-robot-data name travels as the name), ``srdf`` and ``scene`` files;
* a robot YAML's ``urdf`` and ``srdf``; the mesh files of the robot's collision geometry;
* the mesh files of the scene's obstacles and attached objects.

Files of the installed Python packages (example-robot-data's models and meshes) do not travel:
every worker has them installed. :meth:`ProblemSpec.load` writes the files once per process into
a folder named by the spec's digest under the temporary directory, with the same relative layout
(so relative references and ``package://`` URIs resolve as they did), and loads the problem
from there; the loaded problem is cached per process, keyed by the digest. References by
absolute path inside the files are followed as written (such a file must exist on the worker);
a rebuilt problem whose robot or scene hashes differ from the original's is refused by
:meth:`ProblemSpec.load` when given the expected hashes, so a worker never certifies cells of
another problem.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
import sysconfig
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

from .errors import ConfigError
from .fields import read_yaml
from .problem import Problem, load_problem
from .robot import load_robot
from .scene import load_scene

__all__ = ["ProblemSpec", "problem_files"]

#: Loaded problems of this process by (digest, robot override).
_LOADED: dict[str, Problem] = {}
_LOCK = threading.Lock()


def _installed_roots() -> tuple[Path, ...]:
    """Folders of installed packages: files there are on every worker already."""
    roots = {sys.prefix, sys.base_prefix, sysconfig.get_paths()["purelib"],
             sysconfig.get_paths()["platlib"]}
    return tuple(Path(r).resolve() for r in roots if r)


def _is_installed(path: Path, roots: tuple[Path, ...]) -> bool:
    return any(path == r or r in path.parents for r in roots)


def _relative_file(base: Path, value: object) -> Path | None:
    """A file named by a YAML field (relative to ``base``), when it names an existing file."""
    if not isinstance(value, str) or not value:
        return None
    p = Path(value)
    p = p if p.is_absolute() else base / p
    return p.resolve() if p.is_file() else None


def _robot_yaml_files(path: Path) -> list[Path]:
    """A robot YAML and the URDF / SRDF it names."""
    doc = read_yaml(path)
    out = [path]
    for key in ("urdf", "srdf"):
        f = _relative_file(path.parent, doc.get(key))
        if f is not None:
            out.append(f)
    return out


def _robot_files(robot_spec: object, base: Path) -> list[Path]:
    """The files of a robot given as in a problem file (a name: none), with its meshes."""
    f = _relative_file(base, robot_spec)
    if f is None:
        return []
    files = _robot_yaml_files(f) if f.suffix in (".yaml", ".yml") else [f]
    robot = load_robot(f)
    for go in robot.geom_model.geometryObjects:
        mesh = str(getattr(go, "meshPath", "") or "")
        if mesh and Path(mesh).is_file():
            files.append(Path(mesh))
    return files


def _scene_files(scene_file: Path) -> list[Path]:
    """A scene file and the mesh files of its obstacles and attached objects."""
    scene = load_scene(scene_file)
    shapes = list(scene.obstacles)
    for a in scene.attached:
        shapes.extend(a.shapes)
    return [scene_file] + [Path(o.mesh_file) for o in shapes if o.mesh_file]


def problem_files(path: str | os.PathLike, robot: str | None = None) -> list[Path]:
    """Every file a problem is read from (module docstring), resolved, installed ones left out.

    Args:
        path: The problem file.
        robot: The robot override it is loaded with (a name or a file relative to the current
            folder), or None.

    Raises:
        ConfigError: A file it names cannot be read.
    """
    p = Path(path).resolve()
    doc = read_yaml(p)
    files = [p]
    scene: Path | None
    if "start_state" in doc or "goal_constraints" in doc:
        scene = p.parent / f"scene{p.stem[len('request'):]}{p.suffix}"
        files += _scene_files(scene) if scene.is_file() else []
    else:
        if robot is None:
            files += _robot_files(doc.get("robot"), p.parent)
        srdf = _relative_file(p.parent, doc.get("srdf"))
        files += [srdf] if srdf is not None else []
        scene = _relative_file(p.parent, doc.get("scene"))
        files += _scene_files(scene) if scene is not None else []
    if robot is not None:
        files += _robot_files(robot, Path.cwd())
    roots = _installed_roots()
    seen: dict[Path, None] = {}
    for f in files:
        f = f.resolve()
        if f.is_file() and not _is_installed(f, roots):
            seen.setdefault(f)
    return list(seen)


@dataclass(frozen=True)
class ProblemSpec:
    """The files of a problem, as bytes at relative paths (module docstring).

    Attributes:
        entry: The problem file's path inside :attr:`files` (POSIX, relative).
        files: ``(relative POSIX path, content)`` of every file, sorted by path.
        robot: The robot override the problem is loaded with: an example-robot-data name, a path
            inside :attr:`files` (when it was a file), or None (the problem file's robot).
        digest: SHA-256 (hex) of everything above; names the spec's folder and cache entry.
    """

    entry: str
    files: tuple[tuple[str, bytes], ...]
    robot: str | None = None
    digest: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        h = hashlib.sha256(f"entry {self.entry}\nrobot {self.robot}\n".encode())
        for rel, data in self.files:
            h.update(f"{rel}\0{len(data)}\0".encode())
            h.update(data)
        object.__setattr__(self, "digest", h.hexdigest())

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_file(cls, path: str | os.PathLike, robot: str | None = None) -> ProblemSpec:
        """The spec of a problem file, as :func:`cspace_ompl.problem.load_problem` reads it
        (only the scene, and a robot given as a file, are loaded to list their meshes).

        Args:
            path: Our problem YAML or a MotionBenchMaker request.
            robot: The ``robot`` argument of ``load_problem`` (a name, or a file relative to the
                current folder), or None.

        Raises:
            ConfigError: A file it names cannot be read.
        """
        files = problem_files(path, robot)
        root = Path(os.path.commonpath([str(f.parent) for f in files]))

        def rel(f: Path) -> str:
            return f.relative_to(root).as_posix()

        robot_file = _relative_file(Path.cwd(), robot) if robot is not None else None
        robot_field = rel(robot_file) if robot_file in files else robot
        contents = tuple(sorted((rel(f), f.read_bytes()) for f in files))
        return cls(rel(Path(path).resolve()), contents, robot_field)

    @classmethod
    def from_problem(cls, problem: Problem) -> ProblemSpec:
        """The spec of a problem loaded from its file (``problem.source``) with its own robot."""
        return cls.from_file(problem.source)

    @property
    def nbytes(self) -> int:
        """Total size of the files [bytes]."""
        return sum(len(data) for _, data in self.files)

    # ------------------------------------------------------------------ rebuilding
    def folder(self) -> Path:
        """Where :meth:`load` writes the files in this process's temporary directory."""
        return Path(tempfile.gettempdir()) / "cspace_ompl-specs" / self.digest[:32]

    def materialize(self) -> Path:
        """Write the files under :meth:`folder` (once: an existing complete folder is reused;
        concurrent writers each fill a private folder and the first rename wins) and return
        the folder."""
        final = self.folder()
        if (final / ".complete").is_file():
            return final
        final.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.", dir=final.parent))
        try:
            for rel, data in self.files:
                if ".." in PurePosixPath(rel).parts or PurePosixPath(rel).is_absolute():
                    raise ConfigError(rel, "", "a problem spec's file lies outside its folder")
                target = tmp.joinpath(*PurePosixPath(rel).parts)
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_bytes(data)
            (tmp / ".complete").write_bytes(b"")
            try:
                os.rename(tmp, final)
            except OSError:
                if not (final / ".complete").is_file():
                    raise
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        return final

    def load(self, robot_hash: str | None = None, scene_hash: str | None = None) -> Problem:
        """The problem, loaded from the files (once per process; later calls return the cached
        object).

        Args:
            robot_hash, scene_hash: The ``content_hash()`` values the problem must have (None:
                not checked).

        Raises:
            ConfigError: The files do not load, or the loaded robot or scene hashes differ from
                the expected ones (a file outside the spec differs on this machine).
        """
        with _LOCK:
            problem = _LOADED.get(self.digest)
            if problem is None:
                folder = self.materialize()
                robot = self.robot
                if robot is not None and any(rel == robot for rel, _ in self.files):
                    robot = str(folder.joinpath(*PurePosixPath(robot).parts))
                problem = load_problem(folder.joinpath(*PurePosixPath(self.entry).parts),
                                       robot=robot)
                _LOADED[self.digest] = problem
        for what, want, got in (("robot", robot_hash, problem.robot.content_hash()),
                                ("scene", scene_hash, problem.scene.content_hash())):
            if want is not None and want != got:
                raise ConfigError(self.entry, what,
                                  f"rebuilt from the spec, the {what} hashes {got}, not {want}: "
                                  "a file it refers to by absolute path differs on this machine")
        return problem

"""No traceback on the command line's own inputs: numeric options, map files, ``--q-file``,
output paths, path files, maps built for something else.

Each class of bad input has a parametrised CLI test (exit code 2, exactly one line
``error: ...`` on stderr naming the file or option and the field) and an API test (the
exception type a library caller gets). The robot / scene / problem files have theirs in
tests/test_bad_inputs.py.
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cspace_ompl.cli import main
from cspace_ompl.errors import (ConfigError, ConfigurationError, CSpaceError, MapFileError,
                                MapMismatch, PlanningError)

ROOT = Path(__file__).resolve().parents[1]
SEED = str(ROOT / "configs/problems/seed_2r.yaml")
NARROW = str(ROOT / "configs/problems/narrow_2r.yaml")


def _one_line(capfd, code, *needles):
    out, err = capfd.readouterr()
    lines = err.splitlines()
    assert code == 2, (out, err[:500])
    assert len(lines) == 1 and lines[0].startswith("error: "), err[:800]
    assert "Traceback" not in err
    for n in needles:
        assert str(n) in lines[0], (n, lines[0])
    return lines[0]


@pytest.fixture(scope="module")
def seed_map(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("map") / "m.npz"
    assert main(["build", SEED, "--resolution", "8", "--out", str(path), "-q"]) == 0
    return path


@pytest.fixture(scope="module")
def path_file(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("path") / "p.json"
    p.write_text(json.dumps({"joint_names": ["joint1", "joint2"],
                             "waypoints": [[2.4, 0.3], [2.6, 0.3]]}))
    return p


# ------------------------------------------------------------------------------ numeric options
NUMERIC = [
    (["verify", SEED, "--path", "{path}", "--min-length", "0"], "--min-length", ">= 1e-06"),
    (["verify", SEED, "--path", "{path}", "--min-length", "-1"], "--min-length", ">= 1e-06"),
    (["verify", SEED, "--path", "{path}", "--min-length", "nan"], "--min-length", ">= 1e-06"),
    (["plan", "--time", "0"], "--time", "> 0 [s]"),
    (["plan", "--time", "-1"], "--time", "> 0 [s]"),
    (["plan", "--time", "nan"], "--time", "> 0 [s]"),
    (["plan", "--time", "inf"], "--time", "> 0 [s]"),
    (["plan", "--resolution", "0"], "--resolution", ">= 1"),
    (["plan", "--resolution", "abc"], "--resolution", "whole number"),
    (["plan", "--resolution", "1.5"], "--resolution", "whole number"),
    (["plan", "--seed", "-1"], "--seed", "[0, 2.14748e+09]"),
    (["plan", "--r-min", "nan"], "--r-min", "> 0 [m]"),
    (["build", "--r-min", "0", "--out", "{tmp}/m.npz"], "--r-min", "> 0 [m]"),
    (["build", "--samples", "0", "--out", "{tmp}/m.npz"], "--samples", ">= 1"),
    (["build", "--budget", "-5", "--out", "{tmp}/m.npz"], "--budget", ">= 1"),
    (["build", "--seed", "1e3", "--out", "{tmp}/m.npz"], "--seed", "whole number"),
    (["show", "{map}", "--dims", "abc", "--out", "{tmp}/m.png"], "--dims", "two different"),
    (["show", "{map}", "--dims", "0,0", "--out", "{tmp}/m.png"], "--dims", "two different"),
    (["show", "{map}", "--dims", "0,5", "--out", "{tmp}/m.png"], "dims", "in 0..1"),
    (["show", "{map}", "--slice", "nan", "0", "--out", "{tmp}/m.png"], "--slice", "a number"),
    (["check", "--q", "abc", "0"], "--q", "invalid float"),
    (["bench", "completeness", "--time", "-1", "--out", "{tmp}/r.csv"], "--time", "> 0"),
    (["bench", "completeness", "--trials", "0", "--out", "{tmp}/r.csv"], "--trials", ">= 1"),
    (["bench", "completeness", "--resolutions", "abc", "--out", "{tmp}/r.csv"], "resolutions",
     "'abc'"),
    (["bench", "completeness", "--resolutions", "0,8", "--out", "{tmp}/r.csv"], "resolutions",
     "positive"),
    (["bench", "mbm", "{tmp}", "--baseline", "abc", "--out", "{tmp}/r.csv"], "--baseline",
     "'discrete' or a step > 0"),
    (["bench", "mbm", "{tmp}", "--baseline", "-1", "--out", "{tmp}/r.csv"], "--baseline",
     "'discrete' or a step > 0"),
    (["bench", "mbm", "{tmp}", "--limit", "0", "--out", "{tmp}/r.csv"], "--limit", ">= 1"),
]


@pytest.mark.parametrize("argv, option, valid", NUMERIC,
                         ids=[" ".join(a[:1] + a[-2:]) for a, _, _ in NUMERIC])
def test_cli_numeric_option_out_of_range(tmp_path, capfd, seed_map, path_file, argv, option,
                                         valid):
    argv = [a.format(tmp=tmp_path, map=seed_map, path=path_file) for a in argv]
    capfd.readouterr()
    _one_line(capfd, main(argv), option, valid)
    assert not (tmp_path / "m.npz").exists() and not (tmp_path / "r.csv").exists()


def test_api_numeric_values_out_of_range():
    from cspace_ompl.bench import CompletenessOptions, MbmOptions
    from cspace_ompl.maps.selection import MapOptions
    from cspace_ompl.planning import plan, verify
    from cspace_ompl.problem import load_problem

    problem = load_problem(SEED)
    for bad in (0.0, -1.0, float("nan"), float("inf"), 1e-300, "x"):
        with pytest.raises(ConfigError, match="min_length"):
            verify(problem, [[2.4, 0.3], [2.6, 0.3]], min_length=bad)
    with pytest.raises(ConfigError, match="resolution"):
        MapOptions(resolution=0)
    with pytest.raises(PlanningError, match="time"):
        plan(problem, time=-1.0)
    with pytest.raises(ConfigError, match="trials"):
        CompletenessOptions(trials=0)
    with pytest.raises(ConfigError, match="time"):
        CompletenessOptions(time=float("nan"))
    with pytest.raises(ConfigError, match="baseline"):
        MbmOptions(baseline=-1.0)
    with pytest.raises(ConfigError, match="limit"):
        MbmOptions(limit=0)


# ------------------------------------------------------------------------------ damaged map files
def _rewrite(src: Path, dst: Path, **changes) -> Path:
    with np.load(src, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    arrays.update(changes)
    np.savez_compressed(dst, **arrays)
    return dst


def _member_span(data: bytes, name: str) -> tuple[int, int]:
    """Byte range of a member's compressed data inside a zip file."""
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        info = zf.getinfo(name)
    lh = data[info.header_offset:info.header_offset + 30]
    start = (info.header_offset + 30 + int.from_bytes(lh[26:28], "little")
             + int.from_bytes(lh[28:30], "little"))
    return start, start + info.compress_size


def _replace_member(src: Path, dst: Path, name: str, payload: bytes) -> Path:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            data = payload if info.filename == name else zin.read(info)
            zout.writestr(info.filename, data, compress_type=zipfile.ZIP_DEFLATED)
    return dst


def _npy_header(shape, descr="|u1") -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": descr, "fortran_order": False,
                                               "shape": shape})
    return buf.getvalue()


def _damaged(kind: str, good: Path, tmp: Path) -> Path:
    out = tmp / f"{kind}.npz"
    data = good.read_bytes()
    if kind == "bit_flip":
        a, b = _member_span(data, "labels.npy")
        buf = bytearray(data)
        buf[(a + b) // 2] ^= 0x10
        out.write_bytes(bytes(buf))
    elif kind == "truncated":
        out.write_bytes(data[: len(data) // 2])
    elif kind == "not_a_zip":
        out.write_bytes(b"these are not the arrays you are looking for\n")
    elif kind == "format_version":
        _rewrite(good, out, format_version=np.array(99, dtype=np.int64))
    elif kind == "format_version_text":
        _rewrite(good, out, format_version=np.array("one"))
    elif kind == "kind_numeric":
        _rewrite(good, out, kind=np.array([1, 2, 3]))
    elif kind == "absurd_header":
        _replace_member(good, out, "labels.npy", _npy_header((10 ** 12,)) + b"\x01" * 64)
    elif kind == "absurd_directory":
        # the zip directory claims 2 GiB for a member of a few compressed bytes
        _replace_member(good, out, "", b"")  # a plain copy (no zip64 fields)
        raw = bytearray(out.read_bytes())
        cd = raw.rfind(b"PK\x01\x02")  # the last central directory entry
        raw[cd + 24:cd + 28] = (2 ** 31).to_bytes(4, "little")  # its uncompressed size
        out.write_bytes(bytes(raw))
    elif kind == "edited":  # a whole, valid zip whose labels were changed after saving
        with np.load(good, allow_pickle=False) as z:
            labels = z["labels"].copy()
        _rewrite(good, out, labels=np.ones_like(labels))  # every cell FREE
    elif kind == "pickled":
        _rewrite(good, out, extra=np.array([{"a": 1}], dtype=object))
    elif kind == "directory":
        out.mkdir()
    elif kind == "missing":
        pass
    else:  # pragma: no cover
        raise AssertionError(kind)
    return out


#: damage -> words the one-line message must hold besides the file's name
DAMAGE = {
    "bit_flip": ["labels"],
    "truncated": ["damaged"],
    "not_a_zip": ["not an .npz map file"],
    "format_version": ["format_version: map format version 99"],
    "format_version_text": ["format_version: expected an integer"],
    "kind_numeric": ["kind: expected a string"],
    "absurd_header": ["labels: the header announces shape (1000000000000,)"],
    "absurd_directory": ["the zip directory claims"],
    "pickled": ["extra", "pickled object array"],
    "edited": ["arrays_sha256: the arrays differ"],
    "directory": ["is a directory"],
    "missing": ["map file not found"],
}


@pytest.mark.parametrize("damage", sorted(DAMAGE))
def test_cli_damaged_map_file(tmp_path, capfd, seed_map, damage):
    bad = _damaged(damage, seed_map, tmp_path)
    capfd.readouterr()
    _one_line(capfd, main(["cells", str(bad), "--out", str(tmp_path / "c.npz")]), bad,
              *DAMAGE[damage])
    _one_line(capfd, main(["plan", SEED, "--map", str(bad), "--no-plot"]), bad)


@pytest.mark.parametrize("damage", sorted(DAMAGE))
def test_api_damaged_map_file_is_a_map_file_error(tmp_path, seed_map, damage):
    from cspace_ompl.maps.io import load_map
    from cspace_ompl.problem import load_problem

    bad = _damaged(damage, seed_map, tmp_path)
    with pytest.raises(MapFileError) as ei:
        load_map(bad, problem=load_problem(SEED))
    assert str(ei.value).startswith(f"{bad}: ")


def test_absurd_header_is_refused_before_allocating(tmp_path, seed_map):
    """A header claiming 1e12 cells is refused having read the header: the largest block
    allocated while trying stays far below what it claims."""
    import tracemalloc

    from cspace_ompl.maps.io import read_arrays

    bad = _damaged("absurd_header", seed_map, tmp_path)
    tracemalloc.start()
    try:
        with pytest.raises(MapFileError, match="header announces"):
            read_arrays(bad)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 50_000_000


def test_a_damaged_map_in_the_cache_is_rebuilt_with_a_warning(tmp_path, monkeypatch, capfd,
                                                             caplog):
    monkeypatch.setenv("CSPACE_OMPL_CACHE", str(tmp_path / "cache"))
    monkeypatch.chdir(tmp_path)
    argv = ["plan", SEED, "--resolution", "32", "--no-plot"]
    assert main(argv) == 0
    (cached,) = (tmp_path / "cache").glob("*.npz")
    good = cached.read_bytes()
    a, b = _member_span(good, "labels.npy")
    cached.write_bytes(good[:(a + b) // 2] + bytes([good[(a + b) // 2] ^ 1]) + good[(a + b) // 2 + 1:])
    capfd.readouterr()
    assert main(argv) == 0
    out, err = capfd.readouterr()
    assert "built fresh and saved in the cache" in out and "Traceback" not in err
    (warning,) = [r for r in caplog.records if r.levelname == "WARNING"]
    assert str(cached) in warning.getMessage() and "rebuilding" in warning.getMessage()
    assert main(argv) == 0  # and the rebuilt file serves the next run
    assert "loaded from the cache" in capfd.readouterr()[0]


# ------------------------------------------------------------------------------ --q-file
def _q_file(kind: str, tmp: Path) -> tuple[Path, list[str]]:
    p = tmp / f"{kind}.npy"
    if kind == "strings":
        np.save(p, np.array([["1.0", "2.0"]]))
        return p, ["dtype", "<U3"]
    if kind == "npz":
        p = tmp / "q.npz"
        np.savez(p, q=np.zeros((2, 2)))
        return p, ["an .npz archive", "numpy.save"]
    if kind == "objects":
        np.save(p, np.array([[1.0, None]], dtype=object), allow_pickle=True)
        return p, ["not a readable .npy array"]
    if kind == "shape":
        np.save(p, np.zeros((3, 5)))
        return p, ["shape", "(m, 2)"]
    if kind == "complex":
        np.save(p, np.zeros((1, 2), dtype=complex))
        return p, ["dtype", "complex"]
    if kind == "out_of_limits":
        np.save(p, np.array([[0.0, 0.0], [0.0, 9.0]]))
        return p, ["row 1", "joint2", "outside its limits"]
    if kind == "nan":
        np.save(p, np.array([[0.0, np.nan]]))
        return p, ["row 0", "NaN"]
    if kind == "absurd_header":
        p.write_bytes(_npy_header((10 ** 12, 2), "<f8") + b"\x00" * 64)
        return p, ["not a readable .npy array"]
    if kind == "directory":
        p.mkdir()
        return p, ["is a directory"]
    raise AssertionError(kind)  # pragma: no cover


Q_FILES = ["strings", "npz", "objects", "shape", "complex", "out_of_limits", "nan",
           "absurd_header", "directory"]


# ------------------------------------------------------------------------------ output paths
def _output(kind: str, tmp: Path, ext: str) -> tuple[Path, str]:
    if kind == "directory":
        d = tmp / f"existing{ext}"
        d.mkdir()
        return d, "is an existing directory"
    if kind == "under_a_file":
        f = tmp / "a_file"
        f.write_text("x")
        return f / f"out{ext}", "is a file, not a folder"
    if kind == "extension":
        return tmp / "picture.xyz", "unsupported extension '.xyz'"
    raise AssertionError(kind)  # pragma: no cover


OUTPUTS = [  # (command, the option, its extension, kinds)
    (["build", SEED, "--out", "{out}"], "--out", ".npz", ["directory", "under_a_file"]),
    (["plan", SEED, "--plot", "{out}"], "--plot", ".png", ["directory", "under_a_file",
                                                            "extension"]),
    (["plan", SEED, "--no-plot", "--out", "{out}"], "--out", ".json", ["directory",
                                                                        "under_a_file"]),
    (["show", "{map}", "--out", "{out}"], "--out", ".png", ["directory", "under_a_file",
                                                             "extension"]),
    (["cells", "{map}", "--out", "{out}"], "--out", ".npz", ["directory", "under_a_file"]),
    (["check", SEED, "--q-file", "{q}", "--out", "{out}"], "--out", ".npz", ["directory"]),
    (["bench", "completeness", SEED, "--out", "{out}"], "--out", ".csv", ["directory",
                                                                           "under_a_file"]),
    (["bench", "completeness", SEED, "--out", "{tmp}/r.csv", "--plot", "{out}"], "--plot",
     ".png", ["extension"]),
]
OUTPUT_CASES = [(argv, opt, ext, k) for argv, opt, ext, kinds in OUTPUTS for k in kinds]


@pytest.mark.parametrize("argv, option, ext, kind", OUTPUT_CASES,
                         ids=[f"{a[0]}{opt}-{k}" for a, opt, _, k in OUTPUT_CASES])
def test_cli_unwritable_output_refused_before_any_work(tmp_path, monkeypatch, capfd, seed_map,
                                                       argv, option, ext, kind):
    cache = tmp_path / "cache"
    monkeypatch.setenv("CSPACE_OMPL_CACHE", str(cache))
    out, why = _output(kind, tmp_path, ext)
    q = tmp_path / "q.npy"
    np.save(q, np.zeros((1, 2)))
    argv = [a.format(out=out, map=seed_map, q=q, tmp=tmp_path) for a in argv]
    capfd.readouterr()
    _one_line(capfd, main(argv), out, option, why)
    assert not cache.exists()  # plan built no map
    assert not (tmp_path / "r.csv").exists()  # the benchmark did not run


@pytest.mark.parametrize("kind", ["directory", "under_a_file", "extension"])
def test_api_unwritable_output(tmp_path, kind):
    from cspace_ompl.io_util import check_output_path
    from cspace_ompl.problem import load_problem
    from cspace_ompl.viz import plot_plan

    out, why = _output(kind, tmp_path, ".png")
    with pytest.raises(ConfigError, match=why):
        plot_plan(load_problem(SEED), None, [[2.4, 0.3], [2.6, 0.3]], out)
    if kind != "extension":
        with pytest.raises(ConfigError, match=why):
            check_output_path(out, "out")


# ------------------------------------------------------------------------------ path files
def _path(kind: str, tmp: Path) -> tuple[Path, list[str]]:
    p = tmp / f"{kind}.json"
    doc = {"joint_names": ["joint1", "joint2"], "waypoints": [[2.4, 0.3], [2.6, 0.3]]}
    if kind == "not_json":
        p.write_bytes(b"\x00\xffnot json")
        return p, [""]
    if kind == "joint_names":
        doc["joint_names"] = ["a", "b"]
    elif kind == "short_row":
        doc["waypoints"] = [[2.4, 0.3], [2.6]]
    elif kind == "string_value":
        doc["waypoints"] = [[2.4, "0.3"]]
    elif kind == "empty":
        doc["waypoints"] = []
    p.write_text(json.dumps(doc))
    return p, {"joint_names": ["joint_names"], "short_row": ["waypoints[1]"],
               "string_value": ["waypoints[0][1]"], "empty": ["waypoints"]}[kind]


PATHS = ["not_json", "joint_names", "short_row", "string_value", "empty"]


def _read_q_file(p: Path, problem):
    from cspace_ompl.cli_commands import _load_q_file

    return _load_q_file(str(p), problem.robot)


def _read_path_file(p: Path, problem):
    from cspace_ompl.planning import load_path

    return load_path(p, problem=problem)


#: class -> (make(kind, tmp) -> (file, words), kinds, command line, library call, exceptions)
INPUT_FILES = {
    "q_file": (_q_file, Q_FILES, lambda p: ["check", SEED, "--q-file", str(p)], _read_q_file,
               (ConfigError, ConfigurationError)),
    "path_file": (_path, PATHS, lambda p: ["verify", SEED, "--path", str(p)], _read_path_file,
                  (ConfigError,)),
}
INPUT_CASES = [(cls, kind) for cls, spec in INPUT_FILES.items() for kind in spec[1]]


@pytest.mark.parametrize("cls, kind", INPUT_CASES, ids=[f"{c}-{k}" for c, k in INPUT_CASES])
def test_cli_bad_input_file(tmp_path, capfd, cls, kind):
    make, _, argv, _, _ = INPUT_FILES[cls]
    p, needles = make(kind, tmp_path)
    capfd.readouterr()
    _one_line(capfd, main(argv(p)), p, *needles)


@pytest.mark.parametrize("cls, kind", INPUT_CASES, ids=[f"{c}-{k}" for c, k in INPUT_CASES])
def test_api_bad_input_file(tmp_path, cls, kind):
    from cspace_ompl.problem import load_problem

    make, _, _, read, errors = INPUT_FILES[cls]
    p, _ = make(kind, tmp_path)
    with pytest.raises(errors):
        read(p, load_problem(SEED))


def test_api_verify_degenerate_waypoints():
    from cspace_ompl.planning import verify
    from cspace_ompl.problem import load_problem

    from cspace_ompl.segment import SegmentReason

    three = load_problem(ROOT / "configs/problems/three_link.yaml")
    out = verify(three, [[0.0, 0.0, 0.0], [0.0, 4.0, 0.0]])  # the library answers: not certified
    assert not out.certified and out.reason == SegmentReason.LIMITS
    with pytest.raises(ConfigurationError, match="waypoint 1 contains NaN"):
        verify(three, [[0.0, 0.0, 0.0], [0.0, float("nan"), 0.0]])
    with pytest.raises(ConfigurationError, match="shape"):
        verify(three, np.zeros((0, 3)))
    seed = load_problem(SEED)
    assert verify(seed, [[2.4, 0.3]]).certified  # one free waypoint: a point, certified
    assert not verify(seed, [[1.5707963, 0.0]]).certified  # one waypoint in collision


# ------------------------------------------------------------------------------ map mismatch
def test_cli_map_mismatch_names_the_map_file_and_the_field(tmp_path, capfd, seed_map):
    capfd.readouterr()
    _one_line(capfd, main(["plan", NARROW, "--map", str(seed_map), "--no-plot"]),
              f"{seed_map}: built for another scene")
    _one_line(capfd, main(["show", str(seed_map), "--problem", NARROW, "--out",
                           str(tmp_path / "m.png")]), f"{seed_map}: built for another scene")
    out = tmp_path / "t.npz"
    Path(str(out) + ".partial").write_bytes(seed_map.read_bytes())  # a grid's checkpoint
    _one_line(capfd, main(["build", SEED, "--method", "tree", "--budget", "50", "--out",
                           str(out), "--resume"]), f"{out}.partial: built for another build "
                                                   "parameters")


def test_api_map_mismatch_carries_the_file_and_the_field(seed_map):
    from cspace_ompl.maps.io import load_map
    from cspace_ompl.problem import load_problem

    with pytest.raises(MapMismatch) as ei:
        load_map(seed_map, problem=load_problem(NARROW))
    assert ei.value.source == str(seed_map) and ei.value.what == "scene"
    assert isinstance(ei.value, CSpaceError)


def test_an_os_error_while_writing_is_one_line(tmp_path, capfd, monkeypatch):
    """The disk filling up mid-write (after the output checks passed) is no traceback."""
    import cspace_ompl.io_util as io_util

    def full(path, write):
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(io_util, "_atomic", full)
    out = tmp_path / "m.npz"
    capfd.readouterr()
    _one_line(capfd, main(["build", SEED, "--resolution", "8", "--out", str(out), "-q"]),
              out, "No space left on device")

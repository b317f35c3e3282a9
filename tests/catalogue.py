"""The catalogue of bad inputs (docs/errors.md): each row builds its input, runs it through the
command line and names a fragment of the one line it must get.

A row is ``Row(id, section, what, line, argv, server=..., env=...)``: ``argv(tmp, url)`` writes
whatever files the row needs under ``tmp`` and returns the command line (``url``: the base URL
of the row's local OpenAI-compatible server, when it has one). tests/test_errors_catalogue.py
runs every row and checks that docs/errors.md lists exactly these rows with these lines.
"""

from __future__ import annotations

import json
import struct
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

sys.path.insert(0, str(Path(__file__).parent))
from plan_scene import write_yard  # noqa: E402

from vlmplan.testing import FakeOpenAIServer, Reply  # noqa: E402


@dataclass(frozen=True)
class Row:
    id: str
    section: str
    what: str
    """The bad input, in words."""
    line: str
    """A fragment of the one line on stderr."""
    argv: Callable[[Path, str | None], list[str]]
    server: Callable[[], FakeOpenAIServer] | None = None
    env: dict = field(default_factory=dict)
    """Environment for the run (None values: unset)."""


REQUEST = "fly over the crate"
TINY = {"roadmap": {"n_samples": 40}, "perceive": {"render_size": 32}}


# ---- builders ------------------------------------------------------------------------------------

def _box_obj(tmp: Path, name: str = "box.obj", extra: str = "") -> Path:
    p = tmp / name
    m = trimesh.creation.box((2, 2, 2))
    p.write_text(extra + trimesh.exchange.obj.export_obj(m))
    return p


def _write(tmp: Path, name: str, data: bytes | str) -> Path:
    p = tmp / name
    p.write_bytes(data if isinstance(data, bytes) else data.encode())
    return p


def _glb(tmp: Path) -> bytes:
    return trimesh.creation.box((2, 2, 2)).export(file_type="glb")


def _stl_header(n: int) -> bytes:
    return b"\0" * 80 + struct.pack("<I", n)


def _huge_stl(tmp: Path) -> Path:
    """A binary STL whose header and size say 10,000,000 triangles (sparse on disk: a few kB)."""
    p = tmp / "scan.stl"
    with p.open("wb") as f:
        f.write(_stl_header(10_000_000))
        f.truncate(84 + 50 * 10_000_000)
    return p


def _with_sidecar(tmp: Path, side) -> Path:
    glb = _write(tmp, "site.glb", _glb(tmp))
    text = side if isinstance(side, (str, bytes)) else json.dumps(side)
    _write(tmp, "site.scene.json", text)
    return glb


def _points(tmp: Path, pts: np.ndarray, name: str = "scan.npy") -> Path:
    p = tmp / name
    np.save(p, pts, allow_pickle=False) if name.endswith(".npy") else np.savetxt(p, pts)
    return p


def _object_npy(tmp: Path) -> Path:
    p = tmp / "scan.npy"
    np.save(p, np.array([{"x": 1}, None], dtype=object), allow_pickle=True)
    return p


def _gltf_outside(tmp: Path) -> Path:
    doc = {"asset": {"version": "2.0"}, "images": [{"uri": "../../etc/secret.png"}], "scenes": [{"nodes": []}]}
    return _write(tmp, "site.gltf", json.dumps(doc))


def _mtl_outside(tmp: Path) -> Path:
    _write(tmp, "box.mtl", "newmtl m\nmap_Kd ../../outside/texture.png\n")
    return _box_obj(tmp, extra="mtllib box.mtl\n")


def _plan(tmp: Path, **changes) -> Path:
    plan = {"version": 1, "scene": {"up": "z", "units": "m"},
            "waypoints": [{"position": [0, 0, 1], "poi": None, "look_at": None},
                          {"position": [1, 0, 1], "poi": "box", "look_at": [2, 0, 0]}],
            "visits": [{"poi": "box", "t": 1.0, "position": [1, 0, 1]}],
            "trajectory": {"t": [0, 1, 2], "position": [[0, 0, 1], [1, 0, 1], [2, 0, 1]],
                           "direction": [[1, 0, 0]] * 3}}
    plan.update(changes)
    return _write(tmp, "plan.json", json.dumps(plan))


def _yard(tmp: Path) -> tuple[Path, Path, Path]:
    glb, task, cfg = write_yard(tmp)
    cfg.write_text(json.dumps(TINY))
    return glb, task, cfg


def _openai(tmp: Path, url: str, *extra: str, request: str | None = REQUEST, cache: bool = False) -> list[str]:
    glb, task, cfg = _yard(tmp)
    what = ["--request", request] if request is not None else ["--task", str(task)]
    return ["plan", "--scene", str(glb), *what, "--config", str(cfg), "--vlm", "openai:gpt-4o", "--base-url", url,
            "--segmenter", "ground-truth", *([] if cache else ["--no-cache"]), "--out", str(tmp / "out"),
            "--vlm-opt", "concurrency=1",
            "--vlm-opt", "max_retries=1", "--vlm-opt", "backoff_s=0.01", "--vlm-opt", "timeout_s=0.3", *extra]


def _faulty(*replies: Reply, **kw) -> Callable[[], FakeOpenAIServer]:
    def make():
        return FakeOpenAIServer(**kw).push(*replies)
    return make


def _task(tmp: Path, data, name: str = "task.json") -> Path:
    return _write(tmp, name, data if isinstance(data, (str, bytes)) else json.dumps(data))


def _cfg(tmp: Path, data, name: str = "config.json") -> Path:
    return _write(tmp, name, json.dumps(data))


def plan_lab(*extra: str) -> Callable[[Path, str | None], list[str]]:
    return lambda tmp, url: ["plan", "--scene", "lab", "--request", "inspect the door", "--out", str(tmp / "out"),
                             *extra]


def plan_scene(make: Callable[[Path], Path], request: str = "fly around the box") -> Callable:
    return lambda tmp, url: ["plan", "--scene", str(make(tmp)), "--request", request, "--vlm", "openai:gpt-4o",
                             "--base-url", "http://127.0.0.1:9/v1", "--segmenter", "vlm-box", "--out", str(tmp / "out")]


def plan_task(make: Callable[[Path], Path]) -> Callable:
    return lambda tmp, url: ["plan", "--scene", "lab", "--task", str(make(tmp)), "--out", str(tmp / "out")]


def plan_cfg(data) -> Callable:
    return lambda tmp, url: ["plan", "--scene", "lab", "--request", "inspect the door", "--config",
                             str(_cfg(tmp, data)), "--out", str(tmp / "out")]


def export(make: Callable[[Path], Path], *extra: str, fmt: str = "qgc") -> Callable:
    def argv(tmp, url):
        origin = ["--origin", "47.397,8.545,488"] if fmt == "qgc" and "--origin" not in extra else []
        return ["export", str(make(tmp)), "--format", fmt, "--out", str(tmp / "x.plan"), *origin, *extra]
    return argv


def replay(make: Callable[[Path], Path]) -> Callable:
    def argv(tmp, url):
        glb, _, cfg = _yard(tmp)
        return ["plan", "--scene", str(glb), "--request", REQUEST, "--vlm", f"replay:{make(tmp)}", "--segmenter",
                "ground-truth", "--config", str(cfg), "--out", str(tmp / "out")]
    return argv


def _transcript(tmp: Path, lines: list, raw: bytes = b"") -> Path:
    p = tmp / "transcript.jsonl"
    p.write_bytes(("\n".join(x if isinstance(x, str) else json.dumps(x) for x in lines) + "\n").encode() + raw)
    return p


HEADER = {"transcript": 1, "backend": "openai:gpt-4o@http://127.0.0.1:8000/v1", "image_size": 32}
ENTRY = {"key": "ab" * 32, "kind": "judge", "reply": '{"pois": []}'}


# ---- the rows ------------------------------------------------------------------------------------

M, S, P, T, C, A, R, F, X, E = ("Mesh files", "Sidecars", "Point clouds", "Tasks and requests", "Configs",
                                "Command-line arguments", "VLM replies", "API faults", "Replay transcripts",
                                "Exports")

ROWS: list[Row] = [
    # mesh files
    Row("mesh-missing", M, "a mesh path that does not exist", "scene file not found",
        lambda t, u: ["plan", "--scene", str(t / "nowhere.glb"), "--request", "fly over the boat"]),
    Row("mesh-folder", M, "a folder named like a mesh", "is a folder; give the scene's mesh",
        plan_scene(lambda t: (t / "site.glb").mkdir() or t / "site.glb")),
    Row("mesh-suffix", M, "a file with an unknown suffix (.txt)", "unknown scene format '.txt'",
        plan_scene(lambda t: _write(t, "site.txt", "v 0 0 0"))),
    Row("mesh-empty-glb", M, "an empty (0-byte) GLB", "is empty (0 bytes)",
        plan_scene(lambda t: _write(t, "site.glb", b""))),
    Row("mesh-empty-obj", M, "an empty (0-byte) OBJ", "is empty (0 bytes)",
        plan_scene(lambda t: _write(t, "site.obj", b""))),
    Row("mesh-truncated-glb", M, "a GLB cut in half (a download that stopped)", "is truncated: its header says",
        plan_scene(lambda t: _write(t, "site.glb", _glb(t)[:300]))),
    Row("mesh-truncated-stl", M, "a binary STL shorter than its triangle count", "is truncated: its header counts",
        plan_scene(lambda t: _write(t, "site.stl", _stl_header(1000) + b"\1" * 5000))),
    Row("mesh-text-as-glb", M, "a text file named .glb", "is not a GLB (binary glTF) file",
        plan_scene(lambda t: _write(t, "site.glb", "hello, I am not a mesh"))),
    Row("mesh-png-as-stl", M, "a PNG image named .stl", "is not an STL file",
        plan_scene(lambda t: _write(t, "site.stl", b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 4))),
    Row("mesh-text-as-obj", M, "prose named .obj (no vertices)", "is not an OBJ (text) file",
        plan_scene(lambda t: _write(t, "site.obj", "these are my notes\nabout the site\n"))),
    Row("mesh-not-ply", M, "a file named .ply without the ply magic", "is not a PLY file",
        plan_scene(lambda t: _write(t, "site.ply", "format ascii 1.0\n"))),
    Row("mesh-damaged-ply", M, "a PLY whose data is shorter than its header says", "cannot read",
        plan_scene(lambda t: _write(t, "site.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 3\n"
                                                   b"property float x\nend_header\n\0\1"))),
    Row("mesh-not-off", M, "a file named .off without the OFF header", "is not an OFF file",
        plan_scene(lambda t: _write(t, "site.off", "3 1 0\n0 0 0\n"))),
    Row("mesh-gltf-json", M, "a glTF whose JSON is damaged", "its glTF JSON is damaged",
        plan_scene(lambda t: _write(t, "site.gltf", '{"asset": {"version": "2.0"}, "meshes": ['))),
    Row("mesh-nan", M, "an OBJ with a NaN coordinate", "non-finite vertex coordinates",
        plan_scene(lambda t: _write(t, "site.obj", "v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n"))),
    Row("mesh-degenerate-only", M, "a mesh whose every triangle has zero area", "no usable triangle",
        plan_scene(lambda t: _write(t, "site.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nf 1 2 3\nf 2 3 4\n"))),
    Row("mesh-huge-coordinates", M, "coordinates of 1e12 m (georeferenced without an offset)",
        "coordinates up to 1e+12 m", plan_scene(lambda t: _write(t, "site.obj", "".join(
            f"v {x + 1e12} {y} {z}\n" for x, y, z in trimesh.creation.box((2, 2, 2)).vertices)
            + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in trimesh.creation.box((2, 2, 2)).faces)))),
    Row("mesh-10M-triangles", M, "a 10,000,000-triangle STL (refused from its header, before any memory is spent)",
        "holds 10,000,000 triangles; vlmplan loads at most 5,000,000", plan_scene(_huge_stl)),
    Row("mesh-texture-outside", M, "a glTF whose texture path leaves the scene's folder (../../etc/secret.png)",
        "leaves the scene's folder", plan_scene(_gltf_outside)),
    Row("mesh-mtllib-outside", M, "an OBJ whose material library is an absolute path elsewhere",
        "leaves the scene's folder", plan_scene(lambda t: _box_obj(t, extra="mtllib /etc/passwd\n"))),
    Row("mesh-mtl-texture-outside", M, "a material whose texture path leaves the scene's folder",
        "texture (in the .mtl) path", plan_scene(_mtl_outside)),
    Row("mesh-points-only", M, "an OBJ with vertices and no faces", "the file holds no triangles (a point cloud?",
        plan_scene(lambda t: _write(t, "site.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"))),

    # sidecars
    Row("sidecar-not-json", S, "a sidecar that is not JSON", "is not valid JSON", plan_scene(
        lambda t: _with_sidecar(t, "{up: z}"))),
    Row("sidecar-not-utf8", S, "a sidecar in Latin-1", "is not UTF-8 text", plan_scene(
        lambda t: _with_sidecar(t, '{"description": "Stra\xdfe"}'.encode("latin-1")))),
    Row("sidecar-array", S, "a sidecar holding a list", "must hold a JSON object", plan_scene(
        lambda t: _with_sidecar(t, []))),
    Row("sidecar-unknown-key", S, "an unknown key (colour)", "unknown keys ['colour']", plan_scene(
        lambda t: _with_sidecar(t, {"colour": "red"}))),
    Row("sidecar-up", S, "up: 'north'", "up must be one of x, y, z", plan_scene(
        lambda t: _with_sidecar(t, {"up": "north"}))),
    Row("sidecar-units", S, "units: 'furlong'", "units must be one of", plan_scene(
        lambda t: _with_sidecar(t, {"units": "furlong"}))),
    Row("sidecar-objects-list", S, "objects given as a list", "objects must be a mapping", plan_scene(
        lambda t: _with_sidecar(t, {"objects": ["box"]}))),
    Row("sidecar-object-not-in-mesh", S, "an object the mesh does not have", "unknown object 'ghost'", plan_scene(
        lambda t: _with_sidecar(t, {"objects": {"ghost": {}}}))),
    Row("sidecar-object-text", S, "an object described by a string", "must be an object {aliases, front, bounds}",
        plan_scene(lambda t: _with_sidecar(t, {"objects": {"geometry_0": "big"}}))),
    Row("sidecar-object-key", S, "an object with an unknown key", "has unknown keys ['colour']", plan_scene(
        lambda t: _with_sidecar(t, {"objects": {"geometry_0": {"colour": "red"}}}))),
    Row("sidecar-aliases-text", S, "aliases as one string, not a list", "aliases must be a list of names",
        plan_scene(lambda t: _with_sidecar(t, {"objects": {"geometry_0": {"aliases": "box"}}}))),
    Row("sidecar-front-zero", S, "a front of zero length", "front must be a non-zero direction", plan_scene(
        lambda t: _with_sidecar(t, {"objects": {"geometry_0": {"front": [0, 0, 0]}}}))),
    Row("sidecar-front-text", S, "a front given as a word", "front must be a non-zero direction", plan_scene(
        lambda t: _with_sidecar(t, {"objects": {"geometry_0": {"front": "north"}}}))),
    Row("sidecar-bounds-flat", S, "object bounds with no volume", "bounds must be two opposite corners", plan_scene(
        lambda t: _with_sidecar(t, {"objects": {"room": {"bounds": [[0, 0, 0], [1, 1, 0]]}}}))),
    Row("sidecar-home", S, "home with two coordinates", "home must be [x, y, z]", plan_scene(
        lambda t: _with_sidecar(t, {"home": [1, 2]}))),
    Row("sidecar-medium", S, "medium: 'lava'", "medium must be 'air' or 'water'", plan_scene(
        lambda t: _with_sidecar(t, {"medium": "lava"}))),
    Row("sidecar-requests-text", S, "requests as one string", "requests must be a list", plan_scene(
        lambda t: _with_sidecar(t, {"requests": "fly over it"}))),
    Row("sidecar-flight-bounds", S, "flight_bounds with one corner", "flight_bounds must be", plan_scene(
        lambda t: _with_sidecar(t, {"flight_bounds": [[0, 0, 0]]}))),
    Row("sidecar-water-level", S, "water_level: 'high'", "water_level must be a number", plan_scene(
        lambda t: _with_sidecar(t, {"water_level": "high"}))),

    # point clouds
    Row("points-too-few", P, "a point cloud of 12 points", "12 distinct points; a scan needs at least 100",
        plan_scene(lambda t: _points(t, np.random.default_rng(0).random((12, 3)), "scan.xyz"))),
    Row("points-one-spot", P, "10,000 copies of one point", "1 distinct points",
        plan_scene(lambda t: _points(t, np.ones((10_000, 3))))),
    Row("points-collinear", P, "500 points on one line", "all lie on one line",
        plan_scene(lambda t: _points(t, np.linspace(0, 1, 500)[:, None] * [[1.0, 2.0, 3.0]]))),
    Row("points-shape", P, "an (N, 2) array", "must be (N, 3) or (N, 6)",
        plan_scene(lambda t: _points(t, np.zeros((200, 2))))),
    Row("points-not-numbers", P, "an .xyz file of words", "cannot read point cloud",
        plan_scene(lambda t: _write(t, "scan.xyz", "north east up\nleft right down\n"))),
    Row("points-pickle", P, "an .npy holding Python objects (a pickle)", "never unpickles",
        plan_scene(_object_npy)),
    Row("points-nan", P, "a point cloud with NaN", "non-finite coordinates",
        plan_scene(lambda t: _points(t, np.vstack([np.random.default_rng(0).random((300, 3)), [[np.nan] * 3]])))),

    # tasks and requests
    Row("task-missing", T, "a task file that does not exist", "task file not found",
        lambda t, u: ["plan", "--scene", "lab", "--task", str(t / "none.json"), "--out", str(t / "out")]),
    Row("task-suffix", T, "a task file named .txt", "must end in .json, .yaml or .yml",
        plan_task(lambda t: _task(t, {"ordered": [{"name": "door"}]}, "task.txt"))),
    Row("task-not-json", T, "a task file that is not JSON", "cannot parse task file",
        plan_task(lambda t: _task(t, '{"ordered": [door]}'))),
    Row("task-not-utf8", T, "a task file in Latin-1", "is not UTF-8 text",
        plan_task(lambda t: _task(t, '{"ordered": [{"name": "T\xfcr"}]}'.encode("latin-1")))),
    Row("task-duplicate-poi", T, "the same POI twice", "POI named twice: door",
        plan_task(lambda t: _task(t, {"ordered": [{"name": "door"}, {"name": "Door", "relation": "over"}]}))),
    Row("task-unknown-relation", T, "relation 'beneath'", "unknown relation 'beneath'",
        plan_task(lambda t: _task(t, {"ordered": [{"name": "door", "relation": "beneath"}]}))),
    Row("task-empty", T, "a task with no POI", "the task names no POI",
        plan_task(lambda t: _task(t, {"ordered": [], "unordered": []}))),
    Row("task-unknown-key", T, "a task with an unknown key", "unknown task keys ['priority']",
        plan_task(lambda t: _task(t, {"ordered": [{"name": "door"}], "priority": 1}))),
    Row("task-unknown-object", T, "a POI the scene does not have (oracle)", "unknown object 'submarine'",
        plan_task(lambda t: _task(t, {"ordered": [{"name": "submarine"}]}))),
    Row("task-too-many-pois", T, "a task of 40 POIs", "at most 32 per flight",
        plan_task(lambda t: _task(t, {"unordered": [f"poi {i}" for i in range(40)]}))),
    Row("task-name-not-text", T, "a POI whose name is a number", "a POI needs a non-empty name",
        plan_task(lambda t: _task(t, {"ordered": [{"name": 7}]}))),
    Row("request-empty", T, "an empty request", "the request is empty",
        lambda t, u: ["plan", "--scene", "lab", "--request", "  ", "--out", str(t / "out")]),
    Row("request-stopwords", T, "a request of stopwords only", "names nothing to inspect",
        lambda t, u: ["plan", "--scene", "lab", "--request", "then first the and finally", "--out", str(t / "out")]),
    Row("request-100kB", T, "a 100 kB request", "at most 4,000",
        lambda t, u: ["plan", "--scene", "lab", "--request", "look at the door " * 6000, "--out", str(t / "out")]),
    Row("request-not-utf8", T, "a request with bytes that are not UTF-8", "not valid UTF-8 text",
        lambda t, u: ["plan", "--scene", "lab", "--request", "inspect the d\udcfcr", "--out", str(t / "out")]),
    Row("request-control", T, "a request with a control character", "control character",
        lambda t, u: ["plan", "--scene", "lab", "--request", "inspect the door\x07", "--out", str(t / "out")]),
    Row("request-unknown-object", T, "a request naming what the scene lacks (oracle)", "no known object in",
        lambda t, u: ["plan", "--scene", "harbor", "--request", "fly over the submarine", "--out", str(t / "out")]),
    Row("request-negation", T, "a request with a negation (oracle's rule parser)", "cannot read negation",
        lambda t, u: ["plan", "--scene", "lab", "--request", "inspect the door but not the robot",
                      "--out", str(t / "out")]),

    # configs
    Row("config-unknown-key", C, "an unknown top-level key", "unknown key(s) ['roadmapp'] in config",
        plan_cfg({"roadmapp": {}})),
    Row("config-nested-unknown", C, "an unknown key inside a stage", "unknown key(s) ['samples'] in config.roadmap",
        plan_cfg({"roadmap": {"samples": 10}})),
    Row("config-wrong-type", C, "n_samples given as text", "config.roadmap.n_samples must be an integer, got '800'",
        plan_cfg({"roadmap": {"n_samples": "800"}})),
    Row("config-zero-samples", C, "zero samples", "config.roadmap.n_samples must be in [1, 1000000], got 0",
        plan_cfg({"roadmap": {"n_samples": 0}})),
    Row("config-spacing-zero", C, "spacing 0", "config.roadmap.spacing must be > 0, got 0",
        plan_cfg({"roadmap": {"spacing": 0}})),
    Row("config-negative-seed", C, "a negative roadmap seed", "config.roadmap.seed must be in [0, 4294967295]",
        plan_cfg({"roadmap": {"seed": -3}})),
    Row("config-render-size", C, "renders of 4 pixels", "config.perceive.render_size must be in [16, 4096]",
        plan_cfg({"perceive": {"render_size": 4}})),
    Row("config-bool-text", C, "a switch given as 'yes'", "config.smooth.smooth must be true or false, got 'yes'",
        plan_cfg({"smooth": {"smooth": "yes"}})),
    Row("config-literal", C, "an unknown judging mode", "config.perceive.mode must be one of 'batched', 'per_poi'",
        plan_cfg({"perceive": {"mode": "fast"}})),
    Row("config-start", C, "a start with two coordinates", "config.start must be",
        plan_cfg({"start": [1, 2]})),
    Row("config-nan", C, "a NaN margin (YAML .nan)", "config.roadmap.margin must be a number or null",
        lambda t, u: ["plan", "--scene", "lab", "--request", "inspect the door", "--config",
                      str(_write(t, "config.yaml", "roadmap:\n  margin: .nan\n")), "--out", str(t / "out")]),
    Row("config-stage-not-mapping", C, "a stage given as a number", "config.roadmap must be a mapping",
        plan_cfg({"roadmap": 5})),
    Row("config-vehicle", C, "an unknown vehicle", "config.vehicle must be one of auto, tello",
        plan_cfg({"vehicle": "jet"})),
    Row("config-route-method", C, "an unknown routing method", "config.route_method must be one of auto",
        plan_cfg({"route_method": "magic"})),
    Row("config-ablation", C, "an unknown ablation", "unknown ablation 'no_roadmap'",
        plan_lab("--ablation", "no_roadmap")),

    # command-line arguments
    Row("cli-seed-negative", A, "--seed -1", "argument --seed: must be an integer from 0 to 4294967295, got -1",
        plan_lab("--seed", "-1")),
    Row("cli-seed-text", A, "--seed abc", "argument --seed: must be an integer", plan_lab("--seed", "abc")),
    Row("cli-seed-huge", A, "--seed 2**64", "must be an integer from 0 to 4294967295", plan_lab("--seed", str(2**64))),
    Row("cli-missing-scene", A, "plan without --scene", "the following arguments are required: --scene",
        lambda t, u: ["plan", "--request", "inspect the door"]),
    Row("cli-request-and-task", A, "--request and --task together", "not allowed with argument",
        lambda t, u: ["plan", "--scene", "lab", "--request", "x", "--task", "t.json"]),
    Row("cli-unknown-option", A, "an option plan does not have", "unrecognized arguments: --colour",
        plan_lab("--colour", "red")),
    Row("cli-unknown-command", A, "a command vlmplan does not have", "invalid choice: 'fly'",
        lambda t, u: ["fly"]),
    Row("cli-out-is-file", A, "--out naming an existing file", "is a file, not a folder",
        lambda t, u: plan_lab("--out", str(_write(t, "taken", "x")))(t, u)),
    Row("cli-out-inside-file", A, "--out inside a file", "which is a file, not a folder",
        lambda t, u: plan_lab("--out", str(_write(t, "taken", "x") / "plan"))(t, u)),
    Row("cli-base-url-oracle", A, "--base-url with the oracle", "--base-url is for openai: backends",
        plan_lab("--base-url", "http://localhost:8000/v1")),
    Row("cli-vlm-opt-format", A, "--vlm-opt without '='", "--vlm-opt takes KEY=VALUE", plan_lab("--vlm-opt", "fast")),
    Row("cli-vlm-opt-unknown", A, "an option the backend does not have", "openai: unknown option(s) colour",
        plan_lab("--vlm", "openai:gpt-4o", "--base-url", "http://127.0.0.1:9/v1", "--segmenter", "vlm-box",
                 "--vlm-opt", "colour=red")),
    Row("cli-vlm-opt-value", A, "an option value of the wrong kind", "bad option value",
        plan_lab("--vlm", "openai:gpt-4o", "--base-url", "http://127.0.0.1:9/v1", "--segmenter", "vlm-box",
                 "--vlm-opt", "timeout_s=soon")),
    Row("cli-unknown-backend", A, "--vlm gpt5", "unknown VLM backend 'gpt5'", plan_lab("--vlm", "gpt5")),
    Row("cli-unknown-segmenter", A, "--segmenter sam3", "unknown segmenter 'sam3'", plan_lab("--segmenter", "sam3")),
    Row("cli-unknown-scene", A, "a built-in scene that does not exist", "unknown scene 'atlantis'; built-in scenes",
        lambda t, u: ["plan", "--scene", "atlantis", "--request", "fly over the boat"]),
    Row("cli-on-parse-failure-oracle", A, "--on-parse-failure with the oracle", "--on-parse-failure is for judges",
        plan_lab("--on-parse-failure", "raise")),
    Row("cli-hf-missing", A, "an hf: model directory that does not exist", "hf: no model directory at",
        plan_lab("--vlm", "hf:/nonexistent/qwen", "--segmenter", "vlm-box")),
    Row("cli-segmenter-weights", A, "GroundedSAM directories that do not exist", "GroundingDINO: no model directory",
        plan_lab("--vlm", "openai:gpt-4o", "--base-url", "http://127.0.0.1:9/v1", "--segmenter",
                 "groundedsam:/nope/dino,/nope/sam")),
    Row("cli-no-key", A, "openai: against OpenAI with no key", "needs an API key: set OPENAI_API_KEY",
        plan_lab("--vlm", "openai:gpt-4o", "--segmenter", "vlm-box"), env={"OPENAI_API_KEY": None,
                                                                         "OPENAI_BASE_URL": None}),
    Row("cli-cache-unwritable", A, "a VLM cache folder inside a file", "VLM cache folder",
        lambda t, u: _openai(t, "http://127.0.0.1:9/v1", cache=True),
        env={"VLMPLAN_CACHE": "/etc/passwd/vlm-cache"}),
    Row("cli-bench-unknown", A, "vlmplan bench everything", "unknown benchmark 'everything'",
        lambda t, u: ["bench", "everything"]),
    Row("cli-bench-soak-only", A, "--n with a benchmark other than soak", "--n is for 'vlmplan bench soak'",
        lambda t, u: ["bench", "route", "--n", "5"]),
    Row("cli-bench-latency", A, "--latency out of range for bench vlm", "--latency must be between 0 and 60",
        lambda t, u: ["bench", "vlm", "--latency", "-1"]),
    Row("cli-bench-latency-only", A, "--latency with a benchmark other than vlm", "--latency is for 'vlmplan bench vlm'",
        lambda t, u: ["bench", "calls", "--latency", "0.5"]),

    # VLM replies (on_parse_failure=raise; the default counts them as 'no' and goes on)
    Row("reply-prose", R, "a judge that answers in prose", "no JSON object in reply",
        lambda t, u: _openai(t, u, "--on-parse-failure", "raise", request=None),
        server=lambda: FakeOpenAIServer(judge_rule=lambda poi, body: "Yes, I can see it clearly.")),
    Row("reply-truncated", R, "a reply cut mid-JSON", "truncated JSON in reply",
        lambda t, u: _openai(t, u), server=_faulty(*[Reply.malformed('{"ordered": [{"name": "crate", "rel')] * 4)),
    Row("reply-extraction", R, "an extraction reply that is not a task", "extraction reply is not a task",
        lambda t, u: _openai(t, u), server=_faulty(*[Reply.malformed('{"ordered": "everything"}')] * 4)),

    # API faults (retried with backoff first: here 1 retry)
    Row("api-timeouts", F, "every reply slower than the timeout", "timed out after 0.3 s after 2 attempts",
        lambda t, u: _openai(t, u), server=_faulty(*[Reply.slow(1.5)] * 4)),
    Row("api-5xx", F, "HTTP 503 on every try", "HTTP 503 after 2 attempts",
        lambda t, u: _openai(t, u), server=_faulty(*[Reply.error(503)] * 4)),
    Row("api-429-storm", F, "a storm of HTTP 429 (rate limited)", "HTTP 429 after 2 attempts",
        lambda t, u: _openai(t, u), server=_faulty(*[Reply.rate_limited(0.01)] * 4)),
    Row("api-reset-mid-body", F, "the connection reset in the middle of a reply", "connection error",
        lambda t, u: _openai(t, u), server=_faulty(*[Reply.reset_mid_body(15)] * 4)),
    Row("api-not-json", F, "HTTP 200 with an HTML page for a body", "replies that are not JSON",
        lambda t, u: _openai(t, u), server=_faulty(*[Reply.not_json()] * 4)),
    Row("api-not-a-completion", F, "HTTP 200 with JSON that is no chat completion", "the reply has no choices",
        lambda t, u: _openai(t, u), server=_faulty(*[Reply(200, body=b'{"result": "ok"}')] * 4)),
    Row("api-wrong-model", F, "a model name the server rejects (404)", "check the model name",
        lambda t, u: _openai(t, u), server=_faulty(Reply.error(404, "The model `gpt-4o` does not exist"))),
    Row("api-model-not-served", F, "a model the server does not list", "does not serve model 'gpt-4o'; it serves: qwen",
        lambda t, u: _openai(t, u), server=lambda: FakeOpenAIServer(model_name="qwen2.5-vl-7b")),
    Row("api-expired-key", F, "a key the server rejects (expired)", "key rejected (HTTP 401)",
        lambda t, u: _openai(t, u), server=lambda: FakeOpenAIServer(api_key="sk-new"),
        env={"OPENAI_API_KEY": "sk-expired"}),
    Row("api-bad-request", F, "HTTP 400 (the server refuses the request)", "request rejected (HTTP 400)",
        lambda t, u: _openai(t, u), server=_faulty(Reply.error(400, "Invalid image"))),
    Row("api-server-down", F, "no server at --base-url", "cannot reach http://127.0.0.1:9/v1",
        lambda t, u: _openai(t, "http://127.0.0.1:9/v1")),

    # replay transcripts
    Row("replay-missing", X, "a transcript that does not exist", "replay transcript not found",
        replay(lambda t: t / "none.jsonl")),
    Row("replay-truncated", X, "a transcript cut short (the recording was killed)", "cut short",
        replay(lambda t: _transcript(t, [HEADER, json.dumps(ENTRY)[:30]]))),
    Row("replay-no-header", X, "a transcript without its header line", "lacks its header line",
        replay(lambda t: _transcript(t, [ENTRY]))),
    Row("replay-other-run", X, "a transcript of another run or backend", "has no answer for this extract query",
        replay(lambda t: _transcript(t, [HEADER, ENTRY]))),
    Row("replay-edited", X, "a transcript edited so one key has two replies", "again, differently",
        replay(lambda t: _transcript(t, [HEADER, ENTRY, {**ENTRY, "reply": "yes"}]))),
    Row("replay-not-utf8", X, "a transcript with bytes that are not UTF-8", "is not UTF-8 text",
        replay(lambda t: _transcript(t, [HEADER], raw=b"\xff\xfe"))),

    # exports
    Row("export-missing", E, "a plan.json that does not exist", "plan file not found",
        export(lambda t: t / "none" / "plan.json")),
    Row("export-corrupt", E, "a plan.json cut short", "it is not a complete plan.json",
        export(lambda t: _write(t, "plan.json", '{"version": 1, "waypoints": ['))),
    Row("export-newer-version", E, "a plan.json of version 2", "written by a newer vlmplan: upgrade vlmplan",
        export(lambda t: _plan(t, version=2))),
    Row("export-not-a-plan", E, "a plan.json holding a list", "a plan must be a dict",
        export(lambda t: _write(t, "plan.json", "[1, 2, 3]"))),
    Row("export-missing-keys", E, "a plan.json without a trajectory", "plan is missing required keys: trajectory",
        export(lambda t: _write(t, "plan.json", '{"version": 1, "waypoints": [], "visits": []}'))),
    Row("export-nan", E, "a plan.json with NaN positions", "contains NaN or infinite values",
        export(lambda t: _plan(t, trajectory={"t": [0, 1], "position": [[0, 0, 1], [float("nan"), 0, 1]],
                                              "direction": [[1, 0, 0]] * 2}))),
    Row("export-origin-range", E, "an origin at latitude 95", "latitude must be in [-89, 89]",
        export(lambda t: _plan(t), "--origin", "95,8,400")),
    Row("export-origin-text", E, "an origin that is not three numbers", "origin must be (lat_deg, lon_deg, alt_m)",
        export(lambda t: _plan(t), "--origin", "zurich")),
    Row("export-origin-missing", E, "a QGroundControl export without an origin", "qgc export needs origin",
        lambda t, u: ["export", str(_plan(t)), "--format", "qgc", "--out", str(t / "x.plan")]),
    Row("export-origin-tello", E, "--origin with a Tello export", "--origin is for --format qgc",
        export(lambda t: _plan(t), "--origin", "47,8,400", fmt="tello")),
    Row("export-format", E, "an unknown export format", "unknown export format 'kml'",
        lambda t, u: ["export", str(_plan(t)), "--format", "kml"]),
    Row("export-out-unwritable", E, "an export written inside a file", "cannot write",
        lambda t, u: ["export", str(_plan(t)), "--format", "csv", "--out", str(_write(t, "taken", "x") / "x.csv")]),
]

"""The locked environment (requirements.lock, made by `make lock`) against pyproject's ranges.

`make demo` and `make test` install with the lock as pip constraints, so every package the
project or one of its extras names must be pinned there, exactly, at a version its range admits.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LOCK = ROOT / "requirements.lock"
PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([0-9][0-9A-Za-z.+!-]*)$")


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _lock() -> dict[str, str]:
    pins = {}
    for line in LOCK.read_text().splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        m = PIN.match(line.strip())
        assert m, f"requirements.lock: {line!r} is not an exact pin name==version"
        assert _norm(m.group(1)) not in pins, f"{m.group(1)} pinned twice"
        pins[_norm(m.group(1))] = m.group(2)
    return pins


def _requirements() -> list[str]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    reqs = list(project["dependencies"])
    for extra in project["optional-dependencies"].values():
        reqs += [r for r in extra if not r.startswith("vlmplan[")]
    return reqs


def test_every_requirement_is_pinned_within_its_range():
    from packaging.requirements import Requirement

    pins = _lock()
    checked = 0
    for text in _requirements():
        req = Requirement(text)
        if req.marker is not None and not req.marker.evaluate({"sys_platform": "linux", "platform_machine": "x86_64"}):
            continue  # the lock is for Linux x86-64 (its header says so)
        name = _norm(req.name)
        assert name in pins, f"{req.name} (pyproject: {text!r}) is not in requirements.lock; run make lock"
        assert req.specifier.contains(pins[name], prereleases=True), f"{req.name}=={pins[name]} is outside {text!r}"
        checked += 1
    assert checked >= 20


def test_torch_is_the_cpu_release_and_pip_is_pinned():
    pins = _lock()
    assert pins["torch"] == "2.13.0"  # no +cpu: PEP 440 lets ==2.13.0 match the CPU build's local version
    assert "pip" in pins and "setuptools" in pins
    assert "vlmplan" not in pins

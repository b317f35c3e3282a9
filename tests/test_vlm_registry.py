"""The backend registry: spec strings, errors that list the backends, lazy imports, caching."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from vlmplan.errors import UnknownBackend
from vlmplan.vlm import BackendEntry, PromptedVLM, available_backends, make_vlm, register_backend
from vlmplan.vlm import _REGISTRY
from vlmplan.vlm.cache import DiskCache
from vlmplan.vlm.oracle import OracleJudge
from vlmplan.vlm.simulated import SimulatedJudge

ALL = ("oracle", "sim:<model>", "openai:<model>", "hf:<model>", "replay:<file>")


def test_available_backends():
    assert set(ALL) <= set(available_backends())


@pytest.mark.parametrize("spec", ["foo", "gpt-4o", "foo:bar", "oracle:extra", "sim", "openai", "hf:", "replay",
                                  "", "   ", None, 42])
def test_unknown_spec_lists_every_backend(spec):
    with pytest.raises(UnknownBackend) as e:
        make_vlm(spec)
    msg = str(e.value)
    assert repr(str(spec)) in msg
    for form in ALL:
        assert form in msg


def test_specs_make_the_right_backends():
    assert type(make_vlm("oracle")) is OracleJudge
    sim = make_vlm("  sim:gpt-4o ")
    assert isinstance(sim, SimulatedJudge) and sim.model == "gpt-4o"
    assert make_vlm("sim:p=0.75").rates["inside"] == pytest.approx(0.75)
    assert make_vlm("sim:gpt-4o", seed=5).seed == 5  # options reach the backend
    existing = make_vlm("oracle")
    assert make_vlm(existing) is existing  # an instance passes through


def test_make_vlm_stays_light():
    """Making the ground-truth backends imports no heavy package (checked in a fresh process)."""
    code = (
        "import sys, json\n"
        "from vlmplan.vlm import make_vlm\n"
        "make_vlm('oracle'); make_vlm('sim:gpt-4o'); make_vlm('sim:p=0.9')\n"
        "heavy = ['openai', 'torch', 'transformers', 'peft']\n"
        "print(json.dumps({m: m in sys.modules for m in heavy}))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    loaded = json.loads(out.stdout.strip().splitlines()[-1])
    assert not loaded["openai"] and not loaded["torch"] and not loaded["transformers"], loaded
    assert not loaded["peft"], loaded


def test_the_subprocess_check_sees_imports():
    """Control for the test above: the same probe does report a module that was imported."""
    code = "import sys, json, vlmplan.vlm.oracle\nprint(json.dumps('vlmplan.vlm.oracle' in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert json.loads(out.stdout.strip()) is True


class EchoVLM(PromptedVLM):
    spec = "echo"

    def __init__(self, arg: str = "", **options):
        super().__init__()
        self.arg = arg
        self.options = options

    def complete(self, prompt):
        return '{"visible": true, "relation_ok": true}', {}


@pytest.fixture
def echo_backend():
    register_backend(BackendEntry("echo", f"{__name__}:EchoVLM", "test backend", paid=True))
    register_backend(BackendEntry("echo-free", f"{__name__}:EchoVLM", "test backend, free"))
    yield
    _REGISTRY.pop("echo", None)
    _REGISTRY.pop("echo-free", None)


def test_registered_backend_and_cache_defaults(echo_backend, tmp_path, monkeypatch):
    monkeypatch.setenv("VLMPLAN_CACHE", str(tmp_path / "default"))
    assert "echo:<model>" in available_backends()
    paid = make_vlm("echo:tiny", temperature=0)
    assert isinstance(paid, EchoVLM) and paid.arg == "tiny" and paid.options == {"temperature": 0}
    assert isinstance(paid.cache, DiskCache) and paid.cache.root == tmp_path / "default"  # paid: cached
    assert make_vlm("echo:tiny", cache=False).cache is None
    assert make_vlm("echo:tiny", cache=tmp_path / "here").cache.root == tmp_path / "here"
    assert make_vlm("echo-free:x").cache is None  # free backends are not cached by default
    assert isinstance(make_vlm("echo-free:x", cache=True).cache, DiskCache)
    # ground-truth judges are never wrapped
    assert getattr(make_vlm("oracle", cache=True), "cache", None) is None

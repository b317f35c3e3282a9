"""Loading local transformers models (vlmplan.hf_models): one-line errors, device and dtype."""

from __future__ import annotations

import subprocess
import sys

import pytest

from vlmplan.errors import BackendUnavailable, VlmError
from vlmplan.hf_models import DTYPES, load_error, model_dir


def test_model_dir_errors_are_one_line(tmp_path):
    with pytest.raises(BackendUnavailable, match="no model path given; try X"):
        model_dir("", "thing", "try X")
    with pytest.raises(BackendUnavailable, match="no model directory at"):
        model_dir(tmp_path / "nope", "thing")
    (tmp_path / "cfg").mkdir()
    (tmp_path / "cfg" / "config.json").write_text("{}")
    with pytest.raises(BackendUnavailable, match="holds no transformers model"):
        model_dir(tmp_path / "cfg", "thing")
    (tmp_path / "cfg" / "model.safetensors").write_bytes(b"")
    assert model_dir(tmp_path / "cfg", "thing") == tmp_path / "cfg"


def test_load_error_keeps_the_first_line():
    e = load_error("CLIP", "/m", ValueError("bad config\nsecond line"))
    assert isinstance(e, BackendUnavailable) and str(e) == "CLIP: cannot load /m: ValueError: bad config"


def test_device_and_dtype():
    pytest.importorskip("torch")
    import torch

    from vlmplan.hf_models import resolve_device, resolve_dtype

    assert resolve_device("cpu") == "cpu" and resolve_device("auto") in ("cpu", "cuda")
    assert resolve_dtype("auto", "cpu") is torch.float32 and resolve_dtype("bfloat16", "cpu") is torch.bfloat16
    assert resolve_dtype(torch.float16, "cpu") is torch.float16 and "float16" in DTYPES
    with pytest.raises(VlmError, match="valid: auto, float32, bfloat16, float16"):
        resolve_dtype("float8", "cpu")


def test_importing_stays_light():
    code = ("import sys, vlmplan.hf_models; "
            "assert not [m for m in ('torch', 'transformers') if m in sys.modules]")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)

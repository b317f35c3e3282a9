"""The adapter spec form and the training-manifest overlap check (no model needed), and the
sft-data / sft-train command lines' one-line errors."""

from __future__ import annotations

import json

import pytest

from vlmplan.cli import main
from vlmplan.errors import VlmError
from vlmplan.sft import ADAPTER_MANIFEST, ManifestError, TrainingOverlap, check_not_trained_on
from vlmplan.vlm.hf import adapter_spec, split_adapter_spec


def _adapter(tmp_path, scenes):
    a = tmp_path / "adapter"
    a.mkdir()
    (a / "adapter_config.json").write_text("{}")
    data = {"scenes": [{"name": s, "spec": spec, "source": spec} for s, spec in scenes]}
    (a / ADAPTER_MANIFEST).write_text(json.dumps({"kind": "vlmplan-sft-adapter", "data_manifest": data,
                                                  "scenes": [s for s, _ in scenes]}))
    return a


def test_spec_form_round_trips_and_rejects_empty_sides():
    assert split_adapter_spec("/m/qwen+adapter=/runs/a") == ("/m/qwen", "/runs/a")
    assert split_adapter_spec("/m/qwen") == ("/m/qwen", None)
    assert adapter_spec("/m/qwen", "/runs/a") == "hf:/m/qwen+adapter=/runs/a"
    assert adapter_spec("/m/qwen", None) == "hf:/m/qwen"
    for bad in ("+adapter=/a", "/m+adapter=", "/m+adapter=/a+adapter=/b"):
        with pytest.raises(VlmError, match="hf:BASE_DIR\\+adapter=ADAPTER_DIR"):
            split_adapter_spec(bad)


def test_overlap_is_one_clear_line(tmp_path):
    a = _adapter(tmp_path, [("depot", "/data/scans/depot.glb")])
    for asked in (["lab", "depot"], ["/data/scans/depot.glb"], [str(a.parent / "elsewhere" / "depot.glb")]):
        with pytest.raises(TrainingOverlap) as e:
            check_not_trained_on(a, asked)
        assert "\n" not in str(e.value) and "depot" in str(e.value) and "--allow-overlap" in str(e.value)
    for spec in (f"hf:/m/qwen+adapter={a}", str(a)):
        with pytest.raises(TrainingOverlap):
            check_not_trained_on(spec, ["depot"])
    assert check_not_trained_on(f"hf:/m/qwen+adapter={a}", ["lab", "harbor"]) == []
    with pytest.warns(UserWarning, match="training scene"):
        assert check_not_trained_on(a, ["depot"], allow_overlap=True) == ["depot"]


def test_nothing_to_check_without_an_adapter(tmp_path):
    for spec in ("hf:/m/qwen", "oracle", "sim:gpt-4o", "openai:gpt-4o", "replay:t.jsonl"):
        assert check_not_trained_on(spec, ["depot"]) == []
    bare = tmp_path / "bare"
    bare.mkdir()
    with pytest.raises(ManifestError, match="no sft_manifest.json.*--allow-overlap"):
        check_not_trained_on(bare, ["depot"])
    assert check_not_trained_on(bare, ["depot"], allow_overlap=True) == []


def test_cli_errors_are_one_line_before_any_work(tmp_path, capsys):
    cases = [
        (["sft-data", "--scene", "nowhere", "--out", str(tmp_path / "d")], "unknown scene 'nowhere'"),
        (["sft-data", "--scene", "harbor", "--relations", "over,up", "--out", str(tmp_path / "d")],
         "unknown relation(s) up; valid: over"),
        (["sft-data", "--scene", "harbor", "--format", "csv", "--out", str(tmp_path / "d")],
         "unknown format 'csv'; valid: hf, openai, both"),
        (["sft-train", "--data", str(tmp_path), "--base", str(tmp_path), "--out", str(tmp_path / "a")],
         "no hf.jsonl in"),
    ]
    for argv, msg in cases:
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and msg in err, err
    assert not (tmp_path / "d").exists() and not (tmp_path / "a").exists()


def test_import_sft_is_light():
    import subprocess
    import sys

    code = ("import sys, vlmplan.sft, vlmplan.sft.commands; "
            "print(sorted(m for m in ('torch', 'transformers', 'peft', 'trl') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "[]"

"""sft-train on a tiny random Qwen2.5-VL: the loss on a fixed batch falls, only the language
model's LoRA weights train, the loss covers the answer tokens only, the training text is the
inference prompt, and the saved adapter loads (``hf:BASE+adapter=DIR``) and judges protocol items
of a scene it was not trained on (replies parse or are counted failures). Plumbing, not skill."""

from __future__ import annotations

import csv
import json
import shutil
from contextlib import contextmanager

import pytest

pytest.importorskip("peft")
torch = pytest.importorskip("torch")

from sft_scene import write_depot  # noqa: E402
from tiny_models import make_tiny_qwen25vl  # noqa: E402
from vlmplan.sft import SftDataConfig, SftTrainConfig, generate_sft_data, read_jsonl, train_lora  # noqa: E402

FAST = dict(lora_r=8, lora_alpha=16, lora_dropout=0.0, lr=1e-2, warmup_ratio=0.0, shuffle=False)


@contextmanager
def one_thread():
    """The tiny model's matmuls are slower on 2 threads of a loaded machine than on one."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(n)


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    return make_tiny_qwen25vl(tmp_path_factory.mktemp("sft_qwen"))


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sft_train_data")
    glb = write_depot(tmp)
    full = tmp / "full"
    generate_sft_data([str(glb)], full, SftDataConfig(points=8, render_size=32, image_size=32), progress=False)
    fixed = tmp / "fixed"  # a fixed batch: the first two records
    fixed.mkdir()
    (fixed / "hf.jsonl").write_text("".join((full / "hf.jsonl").read_text().splitlines(True)[:2]))
    shutil.copy(full / "manifest.json", fixed / "manifest.json")
    (fixed / "images").symlink_to(full / "images")
    return fixed


@pytest.fixture(scope="module")
def trained(base, data, tmp_path_factory):
    out = tmp_path_factory.mktemp("sft_adapter") / "adapter"
    with one_thread():
        result = train_lora(data, base, out, SftTrainConfig(max_steps=6, batch_size=2, grad_accum=1, **FAST),
                            progress=False)
    return out, result


def test_loss_falls_on_a_fixed_batch(trained):
    out, result = trained
    losses = result["losses"]
    assert result["steps"] == len(losses) == 6 and result["records"] == 2
    assert losses[-1] < 0.8 * losses[0], losses
    assert sum(b < a for a, b in zip(losses, losses[1:])) >= 4, losses
    with open(out / "train_log.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["step"]) for r in rows] == list(range(1, 7))
    assert [float(r["loss"]) for r in rows] == pytest.approx(losses)
    assert (out / "loss.png").stat().st_size > 1000
    assert result["device"] == "cpu" and result["dtype"] == "float32"


def test_adapter_files_and_training_manifest(trained, base, data):
    out, _ = trained
    assert (out / "adapter_config.json").is_file() and (out / "adapter_model.safetensors").is_file()
    m = json.loads((out / "sft_manifest.json").read_text())
    assert m["kind"] == "vlmplan-sft-adapter" and m["scenes"] == ["depot"]
    assert m["base"] == str(base.resolve()) and m["config"]["lora_r"] == 8
    assert m["data_manifest"]["scenes"][0]["name"] == "depot"


def test_only_language_lora_trains_and_loss_is_on_the_answer(base, data):
    from vlmplan.sft.train import _encode, _example, _load

    _, model, tok, proc, tmpl, dev, dt = _load(base, SftTrainConfig(**FAST))
    trainable = [n for n, p in model.named_parameters() if p.requires_grad]
    assert trainable and all("lora_" in n for n in trainable)
    assert not [n for n in trainable if "visual" in n]
    assert {n.split(".lora_")[0].rsplit(".", 1)[1] for n in trainable} == {
        "q_proj", "k_proj", "v_proj", "o_proj", "gate_proj", "up_proj", "down_proj"}
    rec = read_jsonl(data / "hf.jsonl")[0]
    prompt, answer = _example(rec, data)
    enc, labels = _encode(proc, tok, tmpl, [(prompt, answer)], dev, dt)
    kept = labels[0][labels[0] != -100].tolist()
    assert tok.decode(kept) == answer + tok.eos_token  # the answer and the end of the turn, nothing else
    assert int((enc["input_ids"][0] == proc.image_token_id).sum()) > 0  # the image is in the prompt


def test_adapter_spec_loads_and_judges_an_unseen_scene(trained, base, data):
    from plan_scene import build_yard
    from vlmplan.eval import judge_protocol, sample_protocol
    from vlmplan.sft import TrainingOverlap, check_not_trained_on
    from vlmplan.sft.train import _example
    from vlmplan.vlm import make_vlm
    from vlmplan.vlm.hf import chat_text

    out, _ = trained
    spec = f"hf:{base}+adapter={out}"
    yard = build_yard()
    assert check_not_trained_on(spec, [yard.name]) == []
    with pytest.raises(TrainingOverlap, match="trained on scene.*depot.*--allow-overlap"):
        check_not_trained_on(spec, ["depot"])
    vlm = make_vlm(spec, cache=False, max_new_tokens=24, image_size=32, batch_size=2)
    assert vlm.spec == spec and str(out.resolve()) in vlm.backend_id
    same = make_vlm(f"hf:{base}", adapter=str(out), cache=False, max_new_tokens=24, image_size=32)
    assert same.backend_id == vlm.backend_id
    # the training text is the prompt the backend sends, followed by the answer
    prompt, answer = _example(read_jsonl(data / "hf.jsonl")[0], data)
    assert chat_text(vlm.tokenizer, vlm.chat_template, prompt, answer).startswith(vlm.format_prompt(prompt))
    items = sample_protocol(yard, 1, ("over", "around"), seed=0)[:2]
    with one_thread():
        answers = judge_protocol(items, yard, vlm, progress=False)
    assert len(answers) == len(items)
    unparsed = [a for a in answers if a.reason.startswith("unparseable reply")]
    assert vlm.usage.calls == len(items)
    assert vlm.usage.unparsed_answers == len(unparsed)  # random weights: failures are counted, never a 'yes'
    assert all(not (a.visible or a.relation_ok) for a in unparsed)


def test_winrate_uses_the_adapter(trained, base, tmp_path, monkeypatch):
    """`vlmplan winrate --vlm hf:BASE --adapter DIR` judges the protocol with the base model and with the
    adapter (two rows), on a scene the adapter was not trained on. Small generation budget through the
    backend's defaults would make this slow, so the test shortens replies with a patched default."""
    import vlmplan.vlm.hf as hf
    from plan_scene import write_yard
    from vlmplan.cli import main

    out, _ = trained
    glb, _, _ = write_yard(tmp_path)
    real_init = hf.HFVLM.__init__

    def short(self, path, **kw):  # the defaults a test can afford on CPU
        kw.setdefault("max_new_tokens", 16)
        kw.setdefault("image_size", 32)
        real_init(self, path, **kw)

    monkeypatch.setattr(hf.HFVLM, "__init__", short)
    with one_thread():
        code = main(["winrate", "--vlm", f"hf:{base}", "--adapter", str(out), "--scene", str(glb), "--samples", "1",
                     "--render-size", "32", "--extraction", "0", "--out", str(tmp_path / "wr")])
    assert code == 0
    res = json.loads((tmp_path / "wr" / "winrate.json").read_text())
    keys = [k for k in res if k.startswith("hf:")]
    assert len(keys) == 2 and any("+adapter=" in k for k in keys), keys
    for k in keys:
        assert any(isinstance(v, dict) and v.get("n", 0) > 0 for v in res[k].values())

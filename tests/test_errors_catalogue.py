"""Every row of the catalogue of bad inputs (tests/catalogue.py, docs/errors.md) through the command
line: a non-zero exit, exactly one line on stderr naming what is wrong and what would be right, no
traceback, and nothing written to the output folder.

The rows run in-process (``vlmplan.cli.main``, with a local OpenAI-compatible server in a thread
where a row needs one); a sample also runs as real processes, where a stray warning, log line or
traceback would show on the process's own stderr.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from catalogue import ROWS, Row  # noqa: E402

from vlmplan.cli import main  # noqa: E402

DOC = Path(__file__).resolve().parents[1] / "docs" / "errors.md"
_DOC_ROW = re.compile(r"^\| `([A-Za-z0-9-]+)` \| (.+?) \| `(.+?)` \|$")


def _run_in_process(row: Row, tmp_path: Path, monkeypatch, capsys) -> tuple[int, str]:
    monkeypatch.setenv("VLMPLAN_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("OPENAI_API_KEY", "sk-test-catalogue")
    for k, v in row.env.items():
        if v is None:
            monkeypatch.delenv(k, raising=False)
        else:
            monkeypatch.setenv(k, v)
    server = row.server().start() if row.server else None
    try:
        argv = row.argv(tmp_path, server.base_url if server else None)
        capsys.readouterr()
        try:
            code = main(argv)
        except SystemExit as e:  # argparse's exit, after our one line
            code = e.code
    finally:
        if server is not None:
            server.stop()
    return code, capsys.readouterr().err


def test_the_catalogue_has_at_least_sixty_rows_with_distinct_ids():
    ids = [r.id for r in ROWS]
    assert len(ids) >= 60 and len(set(ids)) == len(ids)
    assert len({r.section for r in ROWS}) == 10


def test_docs_list_exactly_the_catalogue():
    """docs/errors.md has one table row per catalogue row, with the same input and line."""
    doc = {m.group(1): (m.group(2), m.group(3)) for line in DOC.read_text().splitlines()
           if (m := _DOC_ROW.match(line))}
    assert sorted(doc) == sorted(r.id for r in ROWS)
    for r in ROWS:
        assert doc[r.id] == (r.what, r.line), r.id


@pytest.mark.parametrize("row", ROWS, ids=[r.id for r in ROWS])
def test_bad_input_gets_one_clear_line(row, tmp_path, monkeypatch, capsys):
    code, err = _run_in_process(row, tmp_path, monkeypatch, capsys)
    lines = err.splitlines()
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("vlmplan: error: "), err
    assert row.line in lines[0], lines[0]
    assert "Traceback" not in err and "internal error" not in err
    out = tmp_path / "out"
    assert not out.exists() or not any(out.iterdir())  # nothing half-written, nothing at all


SUBPROCESS_SAMPLE = ("mesh-truncated-glb", "sidecar-front-zero", "points-collinear", "request-not-utf8",
                     "config-zero-samples", "cli-seed-negative", "cli-out-is-file", "export-newer-version")


@pytest.mark.parametrize("row_id", SUBPROCESS_SAMPLE)
def test_bad_input_as_a_real_process(row_id, tmp_path):
    row = next(r for r in ROWS if r.id == row_id)
    argv = [a.encode("utf-8", "surrogateescape") for a in row.argv(tmp_path, None)]  # bytes: argv as a shell has it
    r = subprocess.run([sys.executable.encode(), b"-m", b"vlmplan.cli", *argv], capture_output=True, timeout=300,
                       env={**__import__("os").environ, "VLMPLAN_CACHE": str(tmp_path / "cache")})
    err = r.stderr.decode("utf-8", "replace")
    assert r.returncode == 2, err
    assert err.count("\n") == 1 and err.startswith("vlmplan: error: ") and row.line in err, err
    assert r.stdout == b""


def test_an_unwritable_out_fails_before_any_work(tmp_path, monkeypatch, capsys):
    """Nothing is loaded, rendered or asked (not even the server's model list) before --out is checked."""
    import vlmplan.scenes

    from vlmplan.testing import FakeOpenAIServer

    def no(*a, **k):
        raise AssertionError("work was done before --out was checked")

    monkeypatch.setattr(vlmplan.scenes, "load_scene", no)
    blocker = tmp_path / "taken"
    blocker.write_text("a file")
    with FakeOpenAIServer() as server:
        code = main(["plan", "--scene", "harbor", "--request", "fly over the boat", "--vlm", "openai:gpt-4o",
                     "--base-url", server.base_url, "--segmenter", "vlm-box", "--out", str(blocker / "out")])
        assert server.requests == []
    assert code == 2
    assert capsys.readouterr().err.startswith("vlmplan: error: output folder (--out)")

"""One switch for every progress bar: $VLMPLAN_PROGRESS (auto, text, off)."""

from __future__ import annotations

import io

import pytest

from vlmplan.progress import progress_mode, tqdm


def test_text_bars_write_plain_text_and_stay(monkeypatch):
    from tqdm.std import tqdm as std_tqdm

    monkeypatch.setenv("VLMPLAN_PROGRESS", "text")
    out = io.StringIO()
    bar = tqdm(total=3, desc="judging", leave=False, file=out)
    assert type(bar) is std_tqdm and bar.leave  # left on screen, so a saved notebook keeps it
    for _ in range(3):
        bar.update(1)
    bar.close()
    assert "judging" in out.getvalue() and "3/3" in out.getvalue()


def test_off_disables_and_auto_is_tqdm_auto(monkeypatch):
    from tqdm.auto import tqdm as auto_tqdm

    monkeypatch.setenv("VLMPLAN_PROGRESS", "off")
    assert tqdm(total=2).disable
    assert list(tqdm(range(2))) == [0, 1]  # the iterable form still iterates
    monkeypatch.delenv("VLMPLAN_PROGRESS")
    assert progress_mode() == "auto"
    bar = tqdm(total=1, file=io.StringIO())
    assert isinstance(bar, auto_tqdm)
    bar.close()


def test_an_unknown_mode_names_the_valid_ones(monkeypatch):
    monkeypatch.setenv("VLMPLAN_PROGRESS", "widgets")
    with pytest.raises(ValueError, match="auto, text, off"):
        progress_mode()

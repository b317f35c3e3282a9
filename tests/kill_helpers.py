"""Helpers for tests/test_kill_resume.py: the command line run in a child forked from a warm
forkserver (this module, imported there, preloads the heavy modules so each child starts in
milliseconds), a judge rule that answers from the images, and checks on what a killed run left."""

from __future__ import annotations

import hashlib
import json
import os
import sys
from pathlib import Path

import numpy as np  # noqa: F401
import openai  # noqa: F401  (and with it the HTTP client it uses: httpx, or httpx2 in openai 3)
import trimesh  # noqa: F401

import vlmplan.cli  # noqa: F401
import vlmplan.experiments.soak  # noqa: F401
import vlmplan.pipeline  # noqa: F401
import vlmplan.render  # noqa: F401
import vlmplan.viz.figures  # noqa: F401
import vlmplan.viz.meshcat_scene  # noqa: F401
import vlmplan.vlm.openai  # noqa: F401
from vlmplan.atomic import TMP_PREFIX
from vlmplan.testing import image_urls


def run_cli(argv: list[str], env: dict, log: str) -> None:
    """The child: ``vlmplan <argv>`` with ``env``, stdout and stderr to ``log``; exits with its status."""
    os.environ.update(env)
    fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    from vlmplan.cli import main

    code = main(argv)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def judge_rule(poi: dict, body: dict):
    """Visible / relation answers from a hash of the image and the POI: the same views always get
    the same answers (so a resumed run and a clean one agree), different views differ."""
    urls = image_urls(body)
    h = hashlib.sha256(((urls[0]["url"] if urls else "") + poi["name"]).encode()).digest()
    return h[0] % 4 != 0, h[1] % 4 != 0


def prompt_id(record: dict) -> str:
    """What was asked in a chat request (its messages), as a hash."""
    return hashlib.sha256(json.dumps((record.get("body") or {}).get("messages"), sort_keys=True).encode()).hexdigest()


def incomplete_files(folder: Path) -> list[str]:
    """Files under ``folder`` (outside staging folders) that are not complete: a plan.json that does
    not parse, a PNG that does not decode, a scene.html without its end, a transcript line cut."""
    from PIL import Image

    bad = []
    for f in sorted(folder.rglob("*")):
        if not f.is_file() or any(part.startswith(TMP_PREFIX) for part in f.relative_to(folder).parts):
            continue
        try:
            if f.suffix == ".json":
                json.loads(f.read_text())
            elif f.suffix == ".png":
                with Image.open(f) as im:
                    im.load()
            elif f.suffix == ".html":
                assert f.read_text().rstrip().endswith("</html>")
            elif f.suffix == ".jsonl":
                [json.loads(x) for x in f.read_text().splitlines()]
        except Exception as e:  # noqa: BLE001 - any failure to read it whole counts
            bad.append(f"{f.relative_to(folder)}: {type(e).__name__}")
    return bad

"""Test doubles: stand-ins for the outside world, for tests, notebooks and offline demos.

**Nothing here is used by the planner**, and nothing here is a VLM: the answers are scripted.
``import vlmplan`` never imports this package.

* :class:`FakeOpenAIServer` (:mod:`vlmplan.testing.openai_server`): a stdlib-only, scriptable
  OpenAI-compatible chat-completions server on 127.0.0.1 that, by default, answers *yes* to every
  judge question and a fixed task to every extraction; it records every request, so the real
  ``openai:`` backend can be tested end to end without a network or a key.
* :class:`OracleServer` (:mod:`vlmplan.testing.oracle_server`): the same server answering judge
  prompts like the oracle from an annotated twin of the scene (boxes included), with injected
  latency and a tokens-per-minute limit: the real-judge path on unannotated meshes, offline.
"""

from __future__ import annotations

from .openai_server import FakeOpenAIServer, Reply, image_urls, user_text
from .oracle_server import OracleServer

__all__ = ["FakeOpenAIServer", "OracleServer", "Reply", "image_urls", "user_text"]

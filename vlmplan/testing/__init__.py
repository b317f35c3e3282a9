"""Test doubles: stand-ins for the outside world, for tests, notebooks and offline demos.

**Nothing here is used by the planner**, and nothing here is a VLM: the answers are scripted.
``import vlmplan`` never imports this package.

* :class:`FakeOpenAIServer` (:mod:`vlmplan.testing.openai_server`): a stdlib-only, scriptable
  OpenAI-compatible chat-completions server on 127.0.0.1 that, by default, answers *yes* to every
  judge question and a fixed task to every extraction; it records every request, so the real
  ``openai:`` backend can be tested end to end without a network or a key.
"""

from __future__ import annotations

from .openai_server import FakeOpenAIServer, Reply, image_urls, user_text

__all__ = ["FakeOpenAIServer", "Reply", "image_urls", "user_text"]

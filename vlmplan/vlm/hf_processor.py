"""The Qwen2.5-VL processor without torchvision, and where the hf: backend's chat template comes from.

* :func:`image_only_processor_class`: a ``Qwen2_5_VLProcessor`` subclass with no video processor
  (every video processor needs torchvision); with the PIL image processor
  (vlmplan.hf_models.pil_image_processor_class) the whole processor runs without torchvision.
* :func:`read_chat_template`: the model directory's template, else the tokenizer's, else
  :data:`DEFAULT_CHAT_TEMPLATE` (Qwen's format).

transformers is imported when a processor class is first asked for, never at import.
"""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path

#: Used when the model directory ships no chat template: Qwen's format (system / user / assistant
#: turns between <|im_start|> and <|im_end|>, each image as <|vision_start|><|image_pad|><|vision_end|>).
DEFAULT_CHAT_TEMPLATE = (
    "{% for m in messages %}<|im_start|>{{ m['role'] }}\n"
    "{% if m['content'] is string %}{{ m['content'] }}"
    "{% else %}{% for c in m['content'] %}"
    "{% if c['type'] == 'image' or 'image' in c %}<|vision_start|><|image_pad|><|vision_end|>"
    "{% elif c['type'] == 'text' %}{{ c['text'] }}{% endif %}"
    "{% endfor %}{% endif %}<|im_end|>\n{% endfor %}"
    "{% if add_generation_prompt %}<|im_start|>assistant\n{% endif %}"
)


@lru_cache(maxsize=None)
def image_only_processor_class():
    """Qwen2_5_VLProcessor without the video processor (every video processor needs torchvision)."""
    from transformers import Qwen2_5_VLProcessor
    from transformers.processing_utils import ProcessorMixin

    class Qwen25VLImageOnlyProcessor(Qwen2_5_VLProcessor):
        """Qwen2_5_VLProcessor for images only (no torchvision needed)."""

        attributes = ["image_processor", "tokenizer"]  # transformers 4 reads this; 5 reads __init__

        def __init__(self, image_processor=None, tokenizer=None, chat_template=None, **kwargs):
            self.image_token = getattr(tokenizer, "image_token", None) or "<|image_pad|>"
            self.video_token = getattr(tokenizer, "video_token", None) or "<|video_pad|>"
            self.image_token_id = tokenizer.convert_tokens_to_ids(self.image_token)
            self.video_token_id = tokenizer.convert_tokens_to_ids(self.video_token)
            ProcessorMixin.__init__(self, image_processor, tokenizer, chat_template=chat_template)

    return Qwen25VLImageOnlyProcessor


def read_chat_template(path: Path, tokenizer) -> tuple[str, str]:
    """(template, where it came from): the model dir's chat_template.jinja / chat_template.json,
    then the tokenizer's, then :data:`DEFAULT_CHAT_TEMPLATE`."""
    jinja = path / "chat_template.jinja"
    if jinja.is_file():
        return jinja.read_text(), str(jinja)
    js = path / "chat_template.json"
    if js.is_file():
        data = json.loads(js.read_text())
        tmpl = data.get("chat_template") if isinstance(data, dict) else None
        if isinstance(tmpl, str) and tmpl.strip():
            return tmpl, str(js)
    tmpl = getattr(tokenizer, "chat_template", None)
    if isinstance(tmpl, dict):
        tmpl = tmpl.get("default") or next(iter(tmpl.values()), None)
    if isinstance(tmpl, str) and tmpl.strip():
        return tmpl, "tokenizer"
    return DEFAULT_CHAT_TEMPLATE, "default"


__all__ = ["DEFAULT_CHAT_TEMPLATE", "image_only_processor_class", "read_chat_template"]

"""Tiny randomly initialised transformers models, built and saved locally (no hub, no downloads).

Each ``make_tiny_*`` writes a directory that loads with ``from_pretrained`` exactly like a real
checkpoint (config, safetensors weights, tokenizer built with the ``tokenizers`` library, the PIL
image processor's config), so the real loading and inference code of ``vlmplan.vlm.hf``,
``vlmplan.segment.groundedsam`` and ``vlmplan.clip_score`` runs end to end. The weights are random: these
models prove the plumbing, never the perception. Each builds in well under a second.
"""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")

QWEN_SPECIALS = ["<|endoftext|>", "<|im_start|>", "<|im_end|>", "<|vision_start|>", "<|vision_end|>",
                 "<|image_pad|>", "<|video_pad|>"]


def _pil(name: str):
    """The torchvision-free image processor class (``<name>Pil`` in transformers 5, else the slow one)."""
    import transformers

    return getattr(transformers, name + "Pil", None) or getattr(transformers, name)


def make_tiny_qwen25vl(out_dir, chat_template: str | None = None, seed: int = 0) -> Path:
    """A 0.2 M-parameter Qwen2.5-VL with a byte-level BPE tokenizer; ``chat_template`` is saved
    with the tokenizer when given (the real checkpoints ship one). Weights are drawn with a large
    std (0.3) so that replies depend on the prompt and the image (at the default 0.02 a 2-layer
    model answers every prompt alike, which would make batching and adapter checks vacuous)."""
    import torch
    from tokenizers import Tokenizer, decoders, models, pre_tokenizers
    from transformers import PreTrainedTokenizerFast, Qwen2_5_VLConfig, Qwen2_5_VLForConditionalGeneration

    out = Path(out_dir)
    torch.manual_seed(seed)
    byte_vocab = {ch: i for i, ch in enumerate(sorted(pre_tokenizers.ByteLevel.alphabet()))}
    tk = Tokenizer(models.BPE(vocab=byte_vocab, merges=[]))
    tk.pre_tokenizer = pre_tokenizers.ByteLevel(add_prefix_space=False, use_regex=True)
    tk.decoder = decoders.ByteLevel()
    tk.add_special_tokens(QWEN_SPECIALS)
    tok = PreTrainedTokenizerFast(tokenizer_object=tk, eos_token="<|im_end|>", pad_token="<|endoftext|>",
                                  model_max_length=8192)
    if chat_template is not None:
        tok.chat_template = chat_template
    ids = {s: tok.convert_tokens_to_ids(s) for s in QWEN_SPECIALS}
    cfg = Qwen2_5_VLConfig(
        text_config=dict(vocab_size=320, hidden_size=64, intermediate_size=128, num_hidden_layers=2,
                         num_attention_heads=4, num_key_value_heads=2, max_position_embeddings=8192,
                         rope_parameters=dict(rope_type="default", rope_theta=1e6, mrope_section=[2, 3, 3]),
                         bos_token_id=ids["<|endoftext|>"], eos_token_id=ids["<|im_end|>"],
                         pad_token_id=ids["<|endoftext|>"], initializer_range=0.3),
        vision_config=dict(depth=2, hidden_size=32, intermediate_size=64, num_heads=2, patch_size=14,
                           spatial_merge_size=2, temporal_patch_size=2, out_hidden_size=64, window_size=112,
                           fullatt_block_indexes=[1], initializer_range=0.3),
        image_token_id=ids["<|image_pad|>"], video_token_id=ids["<|video_pad|>"],
        vision_start_token_id=ids["<|vision_start|>"], vision_end_token_id=ids["<|vision_end|>"],
    )
    model = Qwen2_5_VLForConditionalGeneration(cfg).eval()
    ip = _pil("Qwen2VLImageProcessor")(patch_size=14, temporal_patch_size=2, merge_size=2,
                                       min_pixels=56 * 56, max_pixels=224 * 224)
    model.save_pretrained(out)
    tok.save_pretrained(out)
    ip.save_pretrained(out)
    return out


def make_tiny_lora_adapter(model_dir, out_dir, rank: int = 4, seed: int = 1) -> Path:
    """A PEFT LoRA adapter on the text tower's q_proj/v_proj with random (non-zero) B matrices, so
    the adapted model really differs from the base."""
    import torch
    from peft import LoraConfig, get_peft_model
    from transformers import AutoModelForImageTextToText

    out = Path(out_dir)
    base = AutoModelForImageTextToText.from_pretrained(model_dir)
    cfg = LoraConfig(r=rank, lora_alpha=2 * rank, target_modules=["q_proj", "v_proj"], lora_dropout=0.0)
    peft_model = get_peft_model(base, cfg)
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for name, p in peft_model.named_parameters():
            if "lora_B" in name:
                p.copy_(torch.randn(p.shape, generator=g) * 0.5)
    peft_model.save_pretrained(out)
    return out


def make_tiny_grounding_dino(out_dir, seed: int = 0) -> Path:
    """A tiny GroundingDINO (Swin backbone, 1-layer BERT text encoder) with a word-level BERT vocab."""
    import torch
    from transformers import BertTokenizer, GroundingDinoConfig, GroundingDinoForObjectDetection

    out = Path(out_dir)
    torch.manual_seed(seed)
    words = ["[PAD]", "[UNK]", "[CLS]", "[SEP]", "[MASK]", ".", "a", "the", "red", "blue", "green", "box",
             "crate", "tower", "tank", "sphere", "car", "house", "roof", "door"]
    tok = BertTokenizer(vocab={w: i for i, w in enumerate(words)})
    cfg = GroundingDinoConfig(
        backbone_config=dict(model_type="swin", image_size=64, patch_size=4, embed_dim=16, depths=[1, 1, 1, 1],
                             num_heads=[1, 1, 2, 2], window_size=4, out_indices=[2, 3, 4]),
        text_config=dict(model_type="bert", vocab_size=len(words), hidden_size=32, num_hidden_layers=1,
                         num_attention_heads=2, intermediate_size=64, max_position_embeddings=64),
        d_model=32, encoder_layers=1, decoder_layers=2,  # decoder_layers=1 breaks tied bbox_embed keys
        encoder_ffn_dim=64, decoder_ffn_dim=64, encoder_attention_heads=2, decoder_attention_heads=2,
        num_queries=20, num_feature_levels=4, encoder_n_points=2, decoder_n_points=2, max_text_len=32,
        disable_custom_kernels=True)
    model = GroundingDinoForObjectDetection(cfg).eval()
    ip = _pil("GroundingDinoImageProcessor")(size={"shortest_edge": 96, "longest_edge": 128})
    model.save_pretrained(out)
    tok.save_pretrained(out)
    ip.save_pretrained(out)
    return out


def make_tiny_sam(out_dir, seed: int = 0, whole_image: bool = False) -> Path:
    """A tiny SAM (128-pixel ViT image encoder, 32-pixel low-resolution masks). ``whole_image``:
    its mask decoder set to answer every prompt with the whole image at a predicted IoU of 1 (a
    segmenter that sees the POI everywhere: random weights predict empty masks, which would never
    let a plan past the saliency threshold)."""
    import torch
    from transformers import SamConfig, SamModel

    out = Path(out_dir)
    torch.manual_seed(seed)
    h = 32
    cfg = SamConfig(
        vision_config=dict(hidden_size=32, output_channels=h, num_hidden_layers=2, num_attention_heads=2,
                           image_size=128, patch_size=16, window_size=4, global_attn_indexes=[1], mlp_dim=64,
                           num_pos_feats=h // 2),
        prompt_encoder_config=dict(hidden_size=h, image_size=128, patch_size=16, mask_input_channels=4),
        mask_decoder_config=dict(hidden_size=h, mlp_dim=64, num_hidden_layers=2, num_attention_heads=2,
                                 iou_head_hidden_dim=h))
    model = SamModel(cfg).eval()
    if whole_image:
        dec = model.mask_decoder
        with torch.no_grad():
            dec.upscale_conv2.weight.zero_()
            dec.upscale_conv2.bias.fill_(1.0)  # every upscaled feature GELU(1) > 0
            for mlp in dec.output_hypernetworks_mlps:
                mlp.proj_out.weight.zero_()
                mlp.proj_out.bias.fill_(1.0)  # mask logits = sum of positive features > 0 everywhere
            dec.iou_prediction_head.proj_out.weight.zero_()
            dec.iou_prediction_head.proj_out.bias.fill_(1.0)
    ip = _pil("SamImageProcessor")(size={"longest_edge": 128}, pad_size={"height": 128, "width": 128},
                                   mask_size={"longest_edge": 32}, mask_pad_size={"height": 32, "width": 32})
    model.save_pretrained(out)
    ip.save_pretrained(out)
    return out


def make_tiny_clip(out_dir, seed: int = 0) -> Path:
    """A tiny CLIP (32-pixel ViT, 2-layer text transformer) with a byte-level BPE CLIPTokenizer."""
    import torch
    from tokenizers import pre_tokenizers
    from transformers import CLIPConfig, CLIPModel, CLIPTokenizer

    out = Path(out_dir)
    torch.manual_seed(seed)
    words = ["a", "photo", "of", "the", "red", "blue", "box", "crate", "tower", "tank", "sphere", "car"]
    vocab = {"<|startoftext|>": 0, "<|endoftext|>": 1}
    for ch in sorted(pre_tokenizers.ByteLevel.alphabet()):
        vocab.setdefault(ch, len(vocab))
        vocab.setdefault(ch + "</w>", len(vocab))
    merges = []
    for w in words:  # left-to-right merges so whole words become single tokens
        if len(w) == 1:
            continue
        cur = w[0]
        for i, ch in enumerate(w[1:]):
            nxt = ch + ("</w>" if i == len(w) - 2 else "")
            merges.append((cur, nxt))
            cur = cur + nxt
            vocab.setdefault(cur, len(vocab))
    tok = CLIPTokenizer(vocab=vocab, merges=merges)
    cfg = CLIPConfig(
        text_config=dict(vocab_size=len(vocab) + 8, hidden_size=32, intermediate_size=64, num_hidden_layers=2,
                         num_attention_heads=2, max_position_embeddings=32, bos_token_id=0, eos_token_id=1,
                         pad_token_id=1),
        vision_config=dict(hidden_size=32, intermediate_size=64, num_hidden_layers=2, num_attention_heads=2,
                           image_size=32, patch_size=8),
        projection_dim=16)
    model = CLIPModel(cfg).eval()
    ip = _pil("CLIPImageProcessor")(size={"shortest_edge": 32}, crop_size={"height": 32, "width": 32})
    model.save_pretrained(out)
    tok.save_pretrained(out)
    ip.save_pretrained(out)
    return out

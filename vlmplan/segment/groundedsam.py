"""GroundedSAM with transformers: GroundingDINO finds the POI's box, SAM segments inside it.

The paper's saliency: GroundingDINO is prompted with the POI's name (``"<poi name>."``), its best
box above ``box_threshold`` is SAM's box prompt, SAM's mask with the highest predicted IoU is the
POI's mask and that predicted IoU (clipped to [0, 1]) is the saliency; a view is a candidate when
saliency > 0.5 (:data:`vlmplan.segment.SALIENCY_THRESHOLD`). No box -> an empty mask, saliency 0.

Weights come from local directories only (e.g. ``IDEA-Research/grounding-dino-tiny`` and
``facebook/sam-vit-base`` saved with ``save_pretrained``); missing ones raise
:class:`~vlmplan.errors.BackendUnavailable`. Image processors are the PIL ones (no torchvision).
torch and transformers are imported when a segmenter is made, never by ``import vlmplan``.
"""

from __future__ import annotations

import inspect
from collections import OrderedDict

import numpy as np

from ..hf_models import (dtype_kwarg, load_error, model_dir, pil_image_processor_class, require_torch_transformers,
                          resolve_device, resolve_dtype)
from ..vlm.types import image_sha
from .types import Segmentation, segmentation_from_mask

_HINT_DINO = "GroundedSAM needs a local GroundingDINO dir (e.g. IDEA-Research/grounding-dino-tiny saved with save_pretrained)"
_HINT_SAM = "GroundedSAM needs a local SAM dir (e.g. facebook/sam-vit-base saved with save_pretrained)"


def grounding_text(poi_name: str) -> str:
    """GroundingDINO's text prompt for a POI: lower case, ending with a period."""
    t = " ".join(str(poi_name).lower().replace("_", " ").split()).rstrip(".")
    return t + "."


class GroundedSAMSegmenter:
    """A :class:`vlmplan.segment.Segmenter` from local GroundingDINO and SAM checkpoints.

    dino_path, sam_path: model directories.
    box_threshold: minimum GroundingDINO box confidence (GroundingDINO's default 0.35).
    text_threshold: minimum token confidence for the box's label (default 0.25).
    device: 'auto' (cuda if available, else cpu), 'cpu', 'cuda', ...
    dtype: 'float32' (default), 'bfloat16', 'float16' or 'auto'.
    """

    def __init__(self, dino_path, sam_path, box_threshold: float = 0.35, text_threshold: float = 0.25,
                 device: str = "auto", dtype: str = "float32", embedding_cache: int = 8):
        self.dino_path = model_dir(dino_path, "GroundingDINO", _HINT_DINO)
        self.sam_path = model_dir(sam_path, "SAM", _HINT_SAM)
        require_torch_transformers("GroundedSAM")
        import torch
        from transformers import (AutoModelForZeroShotObjectDetection, AutoTokenizer, GroundingDinoProcessor,
                                  SamModel, SamProcessor)

        self._torch = torch
        self.box_threshold = float(box_threshold)
        self.text_threshold = float(text_threshold)
        self.device = resolve_device(device)
        self.dtype = resolve_dtype(dtype, self.device)
        kw = {dtype_kwarg(): self.dtype}
        try:
            dino_ip = pil_image_processor_class("GroundingDinoImageProcessor").from_pretrained(self.dino_path)
            dino_tok = AutoTokenizer.from_pretrained(self.dino_path)
            self.dino_processor = GroundingDinoProcessor(image_processor=dino_ip, tokenizer=dino_tok)
            self.dino = AutoModelForZeroShotObjectDetection.from_pretrained(self.dino_path, **kw).to(self.device).eval()
        except (OSError, ValueError, KeyError, TypeError, RuntimeError) as e:
            raise load_error("GroundingDINO", self.dino_path, e) from None
        try:
            sam_ip = pil_image_processor_class("SamImageProcessor").from_pretrained(self.sam_path)
            self.sam_processor = SamProcessor(image_processor=sam_ip)
            self.sam = SamModel.from_pretrained(self.sam_path, **kw).to(self.device).eval()
        except (OSError, ValueError, KeyError, TypeError, RuntimeError) as e:
            raise load_error("SAM", self.sam_path, e) from None
        params = inspect.signature(self.dino_processor.post_process_grounded_object_detection).parameters
        self._threshold_kw = "threshold" if "threshold" in params else "box_threshold"
        self._embeddings: OrderedDict = OrderedDict()
        self._embedding_cache = int(embedding_cache)

    # ---------------------------------------------------------------------------- detection
    def detect(self, rgb: np.ndarray, poi_name: str) -> tuple[np.ndarray, np.ndarray]:
        """GroundingDINO boxes for the POI in an (H, W, 3) uint8 image: ((n, 4) x0, y0, x1, y1
        pixels, (n,) scores), best first, only those above the thresholds."""
        from PIL import Image

        img = Image.fromarray(np.asarray(rgb, np.uint8))
        inputs = self.dino_processor(images=img, text=grounding_text(poi_name), return_tensors="pt").to(self.device)
        if "pixel_values" in inputs:
            inputs["pixel_values"] = inputs["pixel_values"].to(self.dtype)
        with self._torch.inference_mode():
            out = self.dino(**inputs)
        res = self.dino_processor.post_process_grounded_object_detection(
            out, inputs["input_ids"], text_threshold=self.text_threshold,
            target_sizes=[(img.height, img.width)], **{self._threshold_kw: self.box_threshold})[0]
        scores = res["scores"].float().cpu().numpy().reshape(-1)
        boxes = res["boxes"].float().cpu().numpy().reshape(-1, 4)
        order = np.argsort(-scores, kind="stable")
        return boxes[order], scores[order]

    # ---------------------------------------------------------------------------- segmentation
    def _image_embeddings(self, rgb: np.ndarray, inputs):
        """SAM's image embedding, cached per image (several POIs are segmented in the same view)."""
        key = image_sha(rgb)
        emb = self._embeddings.get(key)
        if emb is None:
            with self._torch.inference_mode():
                emb = self.sam.get_image_embeddings(inputs["pixel_values"].to(self.dtype))
            self._embeddings[key] = emb
            while len(self._embeddings) > self._embedding_cache:
                self._embeddings.popitem(last=False)
        else:
            self._embeddings.move_to_end(key)
        return emb

    def segment_box(self, rgb: np.ndarray, box) -> tuple[np.ndarray, float]:
        """SAM with a box prompt: the (H, W) bool mask with the highest predicted IoU, and that IoU."""
        from PIL import Image

        rgb = np.asarray(rgb, np.uint8)
        img = Image.fromarray(rgb)
        inputs = self.sam_processor(images=img, input_boxes=[[[float(v) for v in box]]], return_tensors="pt")
        emb = self._image_embeddings(rgb, inputs)
        with self._torch.inference_mode():
            out = self.sam(image_embeddings=emb, input_boxes=inputs["input_boxes"].to(self.device, self.dtype),
                           multimask_output=True)
        masks = self.sam_processor.post_process_masks(out.pred_masks.float().cpu(), inputs["original_sizes"].cpu(),
                                                      inputs["reshaped_input_sizes"].cpu())[0]
        iou = out.iou_scores.float().cpu().numpy().reshape(-1)
        masks = masks.numpy().reshape(-1, *masks.shape[-2:])
        k = int(np.argmax(iou))
        mask = masks[k].astype(bool)
        h, w = rgb.shape[:2]
        if mask.shape != (h, w):
            import cv2

            mask = cv2.resize(mask.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST).astype(bool)
        return mask, float(np.clip(iou[k], 0.0, 1.0))

    spec = "groundedsam"

    def check_scene(self, scene) -> None:
        """Any scene will do: GroundedSAM sees only the rendered images."""

    def segment(self, view, poi_name: str, scene=None, judgement=None, view_index: int | None = None) -> Segmentation:
        """The POI in one view (a View or an (H, W, 3) uint8 image); ``scene`` is not used (a real
        segmenter sees only pixels)."""
        rgb = np.asarray(getattr(view, "rgb", view), np.uint8)
        boxes, _ = self.detect(rgb, poi_name)
        if len(boxes) == 0:
            return Segmentation(np.zeros(rgb.shape[:2], bool), None, None, 0.0)
        mask, iou = self.segment_box(rgb, boxes[0])
        return segmentation_from_mask(mask, iou)

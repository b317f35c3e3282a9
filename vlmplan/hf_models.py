"""Loading local transformers models: what the hf: judge, GroundedSAM and CLIP share.

Weights come from a local directory only; nothing is fetched. Each helper turns a missing
package, directory or checkpoint into a one-line :class:`~vlmplan.errors.BackendUnavailable`.
torch and transformers are imported inside the helpers, so importing this module stays light.
"""

from __future__ import annotations

from pathlib import Path

from .errors import BackendUnavailable, VlmError

DTYPES = ("auto", "float32", "bfloat16", "float16")

_WEIGHT_FILES = ("model.safetensors", "model.safetensors.index.json", "pytorch_model.bin",
                 "pytorch_model.bin.index.json")


def require_torch_transformers(what: str) -> None:
    """Raise BackendUnavailable (one line) when torch or transformers cannot be imported."""
    try:
        import torch  # noqa: F401
        import transformers  # noqa: F401
    except ImportError as e:
        raise BackendUnavailable(f"{what} needs torch and transformers ({e}); install them with "
                                 "pip install 'vlmplan[hf]'") from None


def model_dir(path, what: str, hint: str = "") -> Path:
    """``path`` as a directory holding a transformers model (config.json + weights), else
    BackendUnavailable naming what is missing."""
    if path is None or str(path).strip() == "":
        raise BackendUnavailable(f"{what}: no model path given{'; ' + hint if hint else ''}")
    p = Path(path).expanduser()
    if not p.is_dir():
        raise BackendUnavailable(f"{what}: no model directory at {p}{'; ' + hint if hint else ''}")
    if not (p / "config.json").is_file() or not any((p / f).is_file() for f in _WEIGHT_FILES):
        raise BackendUnavailable(f"{what}: {p} holds no transformers model (config.json and "
                                 f"model.safetensors or pytorch_model.bin expected){'; ' + hint if hint else ''}")
    return p


def pil_image_processor_class(name: str):
    """The torchvision-free image processor: ``<name>Pil`` (transformers >= 5), else ``<name>``
    (in transformers 4 the class without 'Fast' is the PIL/numpy one)."""
    import transformers

    cls = getattr(transformers, name + "Pil", None)
    if cls is None:
        cls = getattr(transformers, name, None)
    if cls is None:
        raise BackendUnavailable(f"this transformers ({transformers.__version__}) has no {name}")
    return cls


def resolve_device(device: str) -> str:
    """'auto' -> 'cuda' when available, else 'cpu'; anything else is passed to torch."""
    import torch

    if device in (None, "", "auto"):
        return "cuda" if torch.cuda.is_available() else "cpu"
    return str(device)


def resolve_dtype(dtype, device: str):
    """'auto' -> bfloat16 on a GPU that supports it (float16 on one that does not), float32 on CPU."""
    import torch

    if not isinstance(dtype, str):
        return dtype
    if dtype not in DTYPES:
        raise VlmError(f"unknown dtype {dtype!r}; valid: {', '.join(DTYPES)}")
    if dtype == "auto":
        if device.startswith("cuda"):
            return torch.bfloat16 if torch.cuda.is_bf16_supported() else torch.float16
        return torch.float32
    return getattr(torch, dtype)


def dtype_kwarg() -> str:
    """from_pretrained's keyword for the dtype: 'dtype' from transformers 4.56 on, 'torch_dtype' before."""
    import transformers
    from packaging.version import Version

    return "dtype" if Version(transformers.__version__) >= Version("4.56") else "torch_dtype"


def load_error(what: str, path, err: Exception) -> BackendUnavailable:
    msg = str(err).strip().splitlines()[0] if str(err).strip() else ""
    return BackendUnavailable(f"{what}: cannot load {path}: {type(err).__name__}: {msg[:300]}")


__all__ = ["DTYPES", "require_torch_transformers", "model_dir", "pil_image_processor_class",
           "resolve_device", "resolve_dtype", "dtype_kwarg", "load_error"]

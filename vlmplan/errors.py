"""One root error for everything a user can get wrong, with messages that name the valid options.

Every user mistake (a missing mesh, an unknown object, a POI nobody sees, an impossible order, a
malformed VLM reply, an API failure) is raised as a subclass of :class:`VlmplanError`. The
command line prints ``str(err)`` as one line and exits non-zero; it never shows a traceback for
these.
"""

from __future__ import annotations

from collections.abc import Iterable


class VlmplanError(Exception):
    """Root of every error vlmplan raises on purpose."""


def _options(valid: Iterable[object]) -> str:
    return ", ".join(str(v) for v in valid)


class SceneError(VlmplanError):
    """A scene file that cannot be used: missing, unknown format, empty, non-finite, bad sidecar."""


class UnknownScene(SceneError):
    def __init__(self, name: str, available: Iterable[str]):
        super().__init__(f"unknown scene {name!r}; built-in scenes: {_options(available)} (or pass a path)")


class UnknownObject(VlmplanError):
    def __init__(self, name: str, available: Iterable[str], where: str = "scene"):
        super().__init__(f"unknown object {name!r} in {where}; objects: {_options(available)}")


class TaskError(VlmplanError):
    """A task that cannot be read: malformed file, unknown relation, empty POI list."""


class ExtractionError(TaskError):
    """The request could not be turned into a Task."""


class RoadmapError(VlmplanError):
    """The roadmap could not be built (no free space, disconnected graph)."""


class DisconnectedRoadmap(RoadmapError):
    """The roadmap has several components that bridging could not join."""


class PerceptionError(VlmplanError):
    """Stage I failed, e.g. a POI that no roadmap node sees."""


class NoCandidates(PerceptionError):
    def __init__(self, poi: str, relation: str, n_nodes: int):
        super().__init__(
            f"no roadmap node sees POI {poi!r} with relation {relation!r} (judged {n_nodes} nodes); "
            "try more samples (config roadmap.n_samples), a smaller spacing (roadmap.spacing_frac) or a looser relation"
        )


class SegmenterError(PerceptionError):
    """A segmenter that cannot run: unknown spec, missing weights, a scene it cannot serve."""


class UnknownSegmenter(SegmenterError):
    def __init__(self, spec: str, available: Iterable[str]):
        super().__init__(f"unknown segmenter {spec!r}; available: {_options(available)}")


class InfeasibleRoute(VlmplanError):
    """The routing problem has no solution (empty cluster, impossible order, unreachable nodes)."""


class SolverError(VlmplanError):
    """A solver returned something that fails verification, or failed outright."""


class TrajectoryError(VlmplanError):
    """Stage III could not certify a collision-free trajectory."""


class VlmError(VlmplanError):
    """Anything at the VLM boundary."""


class UnknownBackend(VlmError):
    def __init__(self, spec: str, available: Iterable[str]):
        super().__init__(f"unknown VLM backend {spec!r}; available: {_options(available)}")


class ReplyParseError(VlmError):
    """A VLM reply that cannot be parsed. Never taken as a 'yes'."""

    def __init__(self, message: str, raw: str = ""):
        snippet = raw if len(raw) <= 200 else raw[:200] + "..."
        super().__init__(f"{message}; reply was: {snippet!r}")
        self.message = message
        """What the parser objected to, without the reply."""
        self.raw = raw


class BackendUnavailable(VlmError):
    """A backend whose weights, key or package are missing."""


class ApiError(VlmError):
    """The remote API failed after retries, or rejected the key."""


class ReplayMiss(VlmError):
    """A replay transcript has no answer for this query."""


class ExportError(VlmplanError):
    """A plan that cannot be exported in the asked format."""


class ConfigError(VlmplanError):
    """A configuration file or value that is not valid."""


class OutputError(VlmplanError):
    """A file or folder that cannot be written: not writable, a file in the way, a full disk."""


class CacheError(VlmError):
    """The VLM reply cache cannot be written (full disk, permissions); what it holds stays readable."""

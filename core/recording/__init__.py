"""Recordings of runs (public API): what a trial, a plan, a scan or a handover showed, replayable in
3-D with ``tooluse view``.

* :class:`Recorder` collects one from a pybullet world while the run goes on (``sample`` every physics
  step; ``line``, ``marker``, ``goal``, ``image``, ``cloud``; ``figures``); :meth:`Recorder.save`.
* :class:`Recording` the document (``tooluse.recording/1``), :func:`save_recording`,
  :func:`load_recording`.
* :func:`tooluse.core.recording.viewer.serve` shows one in the browser (viser, imported there only).
"""

from ._document import (KINDS, Blob, BodyTrack, Cloud, Contacts, Image, Marker, MeshPart, Polyline, Recording, Span,
                        load_recording, save_recording)
from ._recorder import KIND_COLOURS, Recorder, shape_mesh


def recording_path(base: str, *parts: object) -> str:
    """``base`` with ``-part-part`` put before its suffixes (``run.rec`` -> ``run-push-ur5e-00.rec``):
    the file of one of several recordings a command writes for ``--record base``."""
    from pathlib import Path

    p = Path(base)
    suffix = "".join(p.suffixes) or ".rec"
    stem = p.name[: len(p.name) - len("".join(p.suffixes))] if p.suffixes else p.name
    return str(p.with_name(stem + "".join(f"-{x}" for x in parts) + suffix))


__all__ = ["KINDS", "KIND_COLOURS", "Blob", "BodyTrack", "Cloud", "Contacts", "Image", "Marker", "MeshPart", "Polyline",
           "Recorder", "Recording", "Span", "load_recording", "recording_path", "save_recording", "shape_mesh"]

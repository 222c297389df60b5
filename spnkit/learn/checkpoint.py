"""Checkpoints of a training run: parameters + training state (npz with JSON, no pickle).

A checkpoint is a directory. The whole state lives in one file, ``state.npz``
(network parameters, hard-EM count accumulators, Adam moments and, as the JSON
text array ``meta``, the method, update count, RNG state and history), written
atomically (:func:`spnkit.io.atomic_open`): a crash at any point leaves either the
previous checkpoint or the new one, never a mix, so resuming equals an
uninterrupted run. ``state.json`` (a readable copy of ``meta``) and ``model`` (the
network, ``net.save``) are written after it for people and tools; they are never
read back to resume. Checkpoints written before ``meta`` existed (``state.json`` +
``state.npz``) still load.
"""

from __future__ import annotations

import json
import logging
import os
from typing import Any

import numpy as np

from ..io import atomic_open, check_output_dir
from . import _netops
from .history import FitHistory

__all__ = ["load_state", "save_state"]

log = logging.getLogger("spnkit.learn")

FORMAT = "spnkit-fit-checkpoint"
VERSION = 1


def save_state(directory: str | os.PathLike, net: Any, method: str, state: dict,
               rng: np.random.Generator, history: FitHistory) -> None:
    """Write a checkpoint of the current training run into ``directory`` (one atomic file)."""
    directory = os.fspath(directory)
    check_output_dir(directory, "checkpoint directory")
    arrays = {"param_" + k: np.asarray(v) for k, v in _netops.get_params(net).items()}
    if state.get("accum") is not None:
        arrays["accum"] = np.asarray(state["accum"])
    adam = state.get("adam")
    adam_meta = None
    if adam is not None:
        arrays["adam_m"], arrays["adam_v"] = adam["m"], adam["v"]
        adam_meta = {k: adam[k] for k in ("t", "lr", "betas", "eps")}
    meta = {
        "format": FORMAT, "version": VERSION, "method": method,
        "iteration": int(state["iteration"]), "rng": rng.bit_generator.state,
        "adam": adam_meta, "history": history.to_dict(),
    }
    text = json.dumps(meta)
    with atomic_open(os.path.join(directory, "state.npz"), "wb") as fh:
        np.savez(fh, meta=np.asarray(text), **arrays)
    with atomic_open(os.path.join(directory, "state.json"), "w") as fh:
        fh.write(text)
    if hasattr(net, "save"):
        try:
            net.save(os.path.join(directory, "model"))
        except ImportError as exc:  # model files unavailable: the state above suffices
            log.warning("checkpoint: model file not written (%s)", exc)


def load_state(directory: str | os.PathLike) -> dict | None:
    """Read a checkpoint directory; None if it holds no checkpoint yet."""
    directory = os.fspath(directory)
    npath = os.path.join(directory, "state.npz")
    if not os.path.exists(npath):
        return None
    try:
        with np.load(npath, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        if "meta" in arrays:
            meta = json.loads(str(arrays.pop("meta")))
        else:  # legacy layout: the JSON half in its own file
            with open(os.path.join(directory, "state.json")) as f:
                meta = json.load(f)
    except Exception as exc:  # noqa: BLE001 - zip, zlib, JSON, missing file: unreadable
        raise ValueError(f"checkpoint {directory!r}: unreadable ({type(exc).__name__}: "
                         f"{exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT or \
            int(meta.get("version", 0)) > VERSION:
        got = (meta.get("format"), meta.get("version")) if isinstance(meta, dict) else meta
        raise ValueError(f"checkpoint {directory!r}: expected format {FORMAT} version <= "
                         f"{VERSION}, got {got!r}")
    adam = None
    if meta["adam"] is not None:
        adam = dict(meta["adam"], m=arrays["adam_m"], v=arrays["adam_v"])
    return {
        "method": meta["method"],
        "params": {k[6:]: v for k, v in arrays.items() if k.startswith("param_")},
        "state": {"iteration": int(meta["iteration"]), "accum": arrays.get("accum"),
                  "adam": adam},
        "rng": meta["rng"],
        "history": FitHistory.from_dict(meta["history"]),
    }

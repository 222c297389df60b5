"""Checkpoints of a training run: parameters + training state (JSON + npz, no pickle).

A checkpoint is a directory holding ``state.npz`` (network parameters, hard-EM
count accumulators, Adam moments) and ``state.json`` (method, update count, RNG
state, history), plus ``model`` saved by ``net.save`` when the network has it.
Files are written to a temporary name and moved into place (atomic).
"""

from __future__ import annotations

import json
import logging
import os
import tempfile
from typing import Any

import numpy as np

from . import _netops
from .history import FitHistory

__all__ = ["load_state", "save_state"]

log = logging.getLogger("spnkit.learn")

FORMAT = "spnkit-fit-checkpoint"
VERSION = 1


def _atomic_write(path: str, write) -> None:
    d = os.path.dirname(path) or "."
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".tmp-", suffix=os.path.splitext(path)[1])
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def save_state(directory: str | os.PathLike, net: Any, method: str, state: dict,
               rng: np.random.Generator, history: FitHistory) -> None:
    """Write a checkpoint of the current training run into ``directory``."""
    directory = os.fspath(directory)
    os.makedirs(directory, exist_ok=True)
    arrays = {"param_" + k: np.asarray(v) for k, v in _netops.get_params(net).items()}
    if state.get("accum") is not None:
        arrays["accum"] = np.asarray(state["accum"])
    adam = state.get("adam")
    adam_meta = None
    if adam is not None:
        arrays["adam_m"], arrays["adam_v"] = adam["m"], adam["v"]
        adam_meta = {k: adam[k] for k in ("t", "lr", "betas", "eps")}

    def write_npz(tmp: str) -> None:
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)

    _atomic_write(os.path.join(directory, "state.npz"), write_npz)
    meta = {
        "format": FORMAT, "version": VERSION, "method": method,
        "iteration": int(state["iteration"]), "rng": rng.bit_generator.state,
        "adam": adam_meta, "history": history.to_dict(),
    }

    def write_json(tmp: str) -> None:
        with open(tmp, "w") as f:
            json.dump(meta, f)

    _atomic_write(os.path.join(directory, "state.json"), write_json)
    if hasattr(net, "save"):
        try:
            net.save(os.path.join(directory, "model"))
        except ImportError as exc:  # model files unavailable: the state above suffices
            log.warning("checkpoint: model file not written (%s)", exc)


def load_state(directory: str | os.PathLike) -> dict | None:
    """Read a checkpoint directory; None if it holds no checkpoint yet."""
    directory = os.fspath(directory)
    jpath = os.path.join(directory, "state.json")
    if not os.path.exists(jpath):
        return None
    try:
        with open(jpath) as f:
            meta = json.load(f)
        with np.load(os.path.join(directory, "state.npz")) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, KeyError) as exc:
        raise ValueError(f"checkpoint {directory!r}: unreadable ({exc})") from exc
    if meta.get("format") != FORMAT or int(meta.get("version", 0)) > VERSION:
        raise ValueError(f"checkpoint {directory!r}: expected format {FORMAT} version <= "
                         f"{VERSION}, got {meta.get('format')!r} {meta.get('version')!r}")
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

"""Model files: one ``.spn`` zip archive holding ``model.json`` and ``arrays.npz``
(written and read here; :mod:`spnkit.io` turns them into networks).

Layout (format version 1):

``model.json`` (UTF-8 JSON)::

    {
      "format": "spnkit-model",          # marker: anything else is a foreign file
      "format_version": 1,               # newer versions are refused with a clear error
      "spnkit_version": "0.1.0",
      "num_nodes": N, "num_edges": E, "num_vars": V,
      "node_names": [null | str, ...],   # per node, compiled order
      "leaf_types": [{"kind": "gaussian", "params": ["mean", "std"]}, ...],
      "metadata": {...}                   # user data (JSON values), e.g. class names
    }

``arrays.npz`` (numpy, loaded with ``allow_pickle=False``): ``kind`` (int8, N: 0
indicator, 1 other leaf, 2 sum, 3 product), ``child_ptr`` (N+1), ``child_idx`` (E),
``sum_weights`` (one per sum edge), ``leaf_var``, ``leaf_state``,
``indicator_states`` (N, -1 = unspecified) and per leaf type ``leaf.<kind>.nodes``
and ``leaf.<kind>.<param>`` (the leaf type's packed parameters).

Nodes are stored in the compiled (topological) order, so loading reproduces the
same layout, the same ``net.weights`` order and the same node indices. Loading
checks and validates the arrays themselves (:mod:`spnkit.arrays`, no IR nodes are
built), so a file can never produce an invalid network.
Writes are atomic (temporary file in the same directory, then ``os.replace``).
"""

from __future__ import annotations

import contextlib
import io as _io
import json
import os
import stat
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from .arrays import declared_sizes
from .errors import ModelFileError, OutputPathError

__all__ = ["FORMAT", "FORMAT_VERSION", "atomic_open", "check_output_dir", "check_output_path",
           "read_model", "write_model"]

FORMAT = "spnkit-model"
FORMAT_VERSION = 1


def _make_dir(directory: Path, path: Path, what: str, created: str, unwritable: str) -> None:
    """Create ``directory`` (and its parents) for the output ``path``, or raise
    :class:`~spnkit.errors.OutputPathError` naming ``path`` when an ancestor is a file,
    it cannot be created (``created`` names it in the message) or is not writable."""
    for anc in [directory, *directory.parents]:
        if anc.exists():
            if not anc.is_dir():
                raise OutputPathError(f"{what} {path}: {anc} is a file, not a directory")
            break
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputPathError(f"{what} {path}: cannot create {created} "
                              f"({exc.strerror or exc})") from None
    if not os.access(directory, os.W_OK | os.X_OK):
        raise OutputPathError(f"{what} {path}: {unwritable}")


def check_output_path(path: str | os.PathLike, what: str = "output") -> Path:
    """Check that ``path`` can be written (before any long work) and create its parents.

    Raises :class:`~spnkit.errors.OutputPathError` naming the path when an ancestor is
    a file, the target is a directory, or the directory is not writable. Every writer
    (``atomic_open``) and every CLI output goes through this, so parents are created
    the same way everywhere.
    """
    path = Path(path)
    if path.is_dir():
        raise OutputPathError(f"{what} {path}: is a directory; expected a file path")
    parent = path.parent
    _make_dir(parent, path, what, f"directory {parent}", f"directory {parent} is not writable")
    if path.exists() and not os.access(path, os.W_OK):
        raise OutputPathError(f"{what} {path}: the file exists and is not writable")
    return path


def check_output_dir(path: str | os.PathLike, what: str = "output directory") -> Path:
    """Like :func:`check_output_path` for a directory: create it (and its parents)."""
    path = Path(path)
    _make_dir(path, path, what, "it", "not writable")
    return path


def _umask() -> int:
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    old = os.umask(0o022)  # no /proc: read it the portable way
    os.umask(old)
    return old


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "wb"):
    """Open ``path`` for writing atomically: a temporary file in the same directory,
    fsynced and moved over ``path`` with ``os.replace`` only if the block succeeds.

    Parents are created (:func:`check_output_path`); a new file gets the usual mode
    (``0o666`` minus the umask), an overwritten file keeps its mode.
    """
    path = check_output_path(path)
    try:
        keep = stat.S_IMODE(path.stat().st_mode)
    except FileNotFoundError:
        keep = 0o666 & ~_umask()
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode) as fh:
            yield fh
            fh.flush()
            os.fchmod(fh.fileno(), keep)
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    with atomic_open(path, "wb") as fh:
        fh.write(data)


def write_model(path: str | os.PathLike, arrays: dict[str, np.ndarray], info: dict[str, Any],
                num_params: int, metadata: dict[str, Any]) -> None:
    """Write a network's ``to_arrays`` output and ``metadata`` to ``path`` (atomic)."""
    from . import __version__

    try:
        meta_json = json.loads(json.dumps(metadata))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"metadata: expected JSON-serialisable values ({exc})") from None
    doc = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "spnkit_version": __version__,
        **info,
        "num_params": int(num_params),
        "metadata": meta_json,
    }
    npz = _io.BytesIO()
    np.savez(npz, **arrays)
    buf = _io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("model.json", json.dumps(doc, indent=1))
        zf.writestr("arrays.npz", npz.getvalue())
    _atomic_write_bytes(Path(path), buf.getvalue())


#: bytes of model.json allowed per declared node (names, leaf types), plus a fixed slack
_JSON_BYTES_PER_NODE = 512
_SLACK = 1 << 20


def _array_cap(n_nodes: int, n_edges: int, n_params: int | None) -> int:
    """Most bytes the arrays of a network of this declared size can take (npz included)."""
    params = n_params if n_params is not None else 64 * n_nodes
    return 8 * (8 * n_nodes + 2 * n_edges + params) + _SLACK


def _read_member(zf: zipfile.ZipFile, name: str, cap: int, path: Path, why: str) -> bytes:
    info = zf.getinfo(name)
    if info.file_size > cap:
        raise ModelFileError(
            f"{path}: corrupt or malicious model file ({name} would decompress to "
            f"{info.file_size:,} bytes; {why} allow at most {cap:,})")
    try:
        return zf.read(name)
    except Exception as exc:  # noqa: BLE001 - zlib.error, BadZipFile, CRC, EOF: all corrupt
        raise ModelFileError(f"{path}: corrupt model file ({name}: {type(exc).__name__}: "
                             f"{exc})") from None


def _open_zip(data: Any, path: Path, what: str) -> zipfile.ZipFile:
    try:
        return zipfile.ZipFile(data)
    except Exception:  # noqa: BLE001 - BadZipFile, NotImplementedError (bad version), EOF...
        raise ModelFileError(
            f"{path}: not a spnkit model file (expected {what}; the file is corrupt, "
            "truncated or of another format)"
        ) from None


def read_model(path: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """``(model.json, arrays)`` of a model file, checked up to the arrays' sizes."""
    from .limits import get_limits

    if not path.exists():
        raise FileNotFoundError(f"model file not found: {path}")
    if path.is_dir():
        raise ModelFileError(f"{path}: is a directory, not a spnkit model file")
    zf = _open_zip(path, path, "a zip archive with model.json and arrays.npz")
    with zf:
        names = set(zf.namelist())
        if "model.json" not in names or "arrays.npz" not in names:
            raise ModelFileError(
                f"{path}: not a spnkit model file (missing model.json or arrays.npz; "
                f"found {sorted(names)[:5]})"
            )
        json_cap = _JSON_BYTES_PER_NODE * get_limits().max_nodes + _SLACK
        text = _read_member(zf, "model.json", json_cap, path, "the node limit (max_nodes) "
                            "and the bytes per node name")
        try:
            doc = json.loads(text.decode("utf-8"))
        except (ValueError, UnicodeDecodeError, RecursionError) as exc:
            raise ModelFileError(f"{path}: corrupt model file (model.json: {exc})") from None
        _check_doc(doc, path)
        n, e, _v, p = declared_sizes(doc, path)
        cap = _array_cap(n, e, p)
        why = f"the declared {n:,} nodes and {e:,} edges"
        raw = _read_member(zf, "arrays.npz", cap, path, why)
    inner = _open_zip(_io.BytesIO(raw), path, "arrays.npz to be an npz archive")
    with inner:
        total = sum(i.file_size for i in inner.infolist())
        if total > cap:
            raise ModelFileError(
                f"{path}: corrupt or malicious model file (the arrays would decompress to "
                f"{total:,} bytes; {why} allow at most {cap:,})")
    try:
        with np.load(_io.BytesIO(raw), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except Exception as exc:  # noqa: BLE001 - any numpy failure means a corrupt file
        raise ModelFileError(f"{path}: corrupt array data in model file ({exc})") from None
    return doc, arrays


def _check_doc(doc: Any, path: Path) -> None:
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ModelFileError(f"{path}: not a spnkit model file (no \"format\": \"{FORMAT}\")")
    ver = doc.get("format_version")
    if isinstance(ver, bool) or not isinstance(ver, int):
        raise ModelFileError(f"{path}: corrupt model file (format_version {ver!r})")
    if ver > FORMAT_VERSION:
        raise ModelFileError(
            f"{path}: written by a newer spnkit (format version {ver}, this version reads "
            f"up to {FORMAT_VERSION}); upgrade spnkit to load it"
        )
    meta = doc.get("metadata", {})
    if meta is not None and not isinstance(meta, dict):
        raise ModelFileError(f"{path}: corrupt model file (metadata: expected a JSON object, "
                             f"got {type(meta).__name__})")
    lts = doc.get("leaf_types", [])
    if not isinstance(lts, list) or not all(
            isinstance(lt, dict) and isinstance(lt.get("kind"), str)
            and isinstance(lt.get("params"), list)
            and all(isinstance(q, str) for q in lt["params"]) for lt in lts):
        raise ModelFileError(f"{path}: corrupt model file (leaf_types: expected a list of "
                             '{"kind": str, "params": [str, ...]} objects)')

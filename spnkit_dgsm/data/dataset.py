"""The place dataset container: local grids, virtual scans, labels and poses."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from spnkit.io import atomic_open

from ..geometry import CART_CELLS, KNOWN_CLASSES, N_ANGLES, N_RINGS, NOVEL_CLASSES
from .errors import DatasetError

__all__ = ["KNOWN_CLASSES", "NOVEL_CLASSES", "Dataset", "DatasetError"]

_FORMAT = "spnkit_dgsm.dataset/1"
_ARRAYS = ("polar", "cartesian", "scan", "label", "floor", "x", "y", "theta", "room_id")


class Dataset:
    """Places observed by a robot.

    Attributes: ``polar`` (N, 21, 56) int8 (rings first; 0 unknown, 1 empty,
    2 occupied), ``cartesian`` (N, 36, 36) int8, ``scan`` (N, B) float32 virtual
    360-degree range scan, ``label`` (N,) str, ``floor`` (N,) int, ``x``, ``y``,
    ``theta`` (N,) float (map frame, metres / radians), ``room_id`` (N,) int
    (-1 if none) and ``metadata`` (dict: source, version, seed, parameters,
    ``known_classes``, ``novel_classes``, ``scan_max_range``).
    """

    def __init__(self, polar, cartesian=None, scan=None, label=None, floor=None, x=None, y=None,
                 theta=None, room_id=None, metadata: dict | None = None) -> None:
        polar = np.asarray(polar, dtype=np.int8)
        if polar.size == 0:
            polar = polar.reshape(0, N_RINGS, N_ANGLES)
        if polar.ndim != 3 or polar.shape[1:] != (N_RINGS, N_ANGLES):
            raise ValueError(f"polar must have shape (N, {N_RINGS}, {N_ANGLES}), got {polar.shape}")
        n = polar.shape[0]

        def arr(v, dtype, shape_tail=(), default=0):
            if v is None:
                return np.full((n, *shape_tail), default, dtype=dtype)
            a = np.asarray(v, dtype=dtype)
            if a.size == 0:
                a = a.reshape(0, *shape_tail) if shape_tail else a.reshape(0)
            if a.shape[0] != n:
                raise ValueError(f"expected {n} rows (as polar), got array of shape {a.shape}")
            return a

        self.polar = polar
        self.cartesian = arr(cartesian, np.int8, (CART_CELLS, CART_CELLS))
        if self.cartesian.shape[1:] != (CART_CELLS, CART_CELLS):
            raise ValueError(f"cartesian must have shape (N, 36, 36), got {self.cartesian.shape}")
        self.scan = arr(scan, np.float32, (360,), default=np.nan)
        if self.scan.ndim != 2:
            raise ValueError(f"scan must have shape (N, beams), got {self.scan.shape}")
        self.label = arr(label, str, (), default="")
        if self.label.dtype.kind != "U":
            self.label = self.label.astype(str)
        self.floor = arr(floor, np.int64)
        self.x = arr(x, np.float64)
        self.y = arr(y, np.float64)
        self.theta = arr(theta, np.float64)
        self.room_id = arr(room_id, np.int64, default=-1)
        self.metadata = dict(metadata or {})
        self.metadata.setdefault("known_classes", list(KNOWN_CLASSES))
        self.metadata.setdefault("novel_classes", list(NOVEL_CLASSES))
        self.metadata.setdefault("scan_max_range", 10.0)

    # ------------------------------------------------------------------ basics
    def __len__(self) -> int:
        return int(self.polar.shape[0])

    def __repr__(self) -> str:
        counts = ", ".join(f"{k}={v}" for k, v in self.class_counts().items())
        return f"Dataset(n={len(self)}, floors={sorted(set(self.floor.tolist()))}, {counts})"

    def class_counts(self) -> dict[str, int]:
        """Number of places per label."""
        labels, counts = np.unique(self.label, return_counts=True)
        return {str(k): int(v) for k, v in zip(labels, counts)}

    @property
    def known_classes(self) -> tuple[str, ...]:
        return tuple(self.metadata["known_classes"])

    @property
    def novel_classes(self) -> tuple[str, ...]:
        return tuple(self.metadata["novel_classes"])

    def known_mask(self) -> np.ndarray:
        """True for places whose label is a known (model) class."""
        return np.isin(self.label, list(self.known_classes))

    def novel_mask(self) -> np.ndarray:
        """True for places whose label is a novel class."""
        return np.isin(self.label, list(self.novel_classes))

    def class_index(self) -> np.ndarray:
        """Index of each label in ``known_classes`` (-1 for other labels)."""
        lookup = {c: i for i, c in enumerate(self.known_classes)}
        return np.asarray([lookup.get(str(v), -1) for v in self.label], dtype=np.int64)

    def subset(self, mask) -> Dataset:
        """A new dataset with the rows selected by a boolean mask or index array."""
        idx = np.asarray(mask)
        if idx.dtype == bool and idx.shape != (len(self),):
            raise ValueError(f"boolean mask must have shape ({len(self)},), got {idx.shape}")
        return Dataset(**{k: getattr(self, k)[idx] for k in _ARRAYS},
                       metadata=json.loads(json.dumps(self.metadata)))

    @classmethod
    def concatenate(cls, parts: list[Dataset], metadata: dict | None = None) -> Dataset:
        """Stack datasets row-wise (metadata from the first part unless given)."""
        if not parts:
            raise ValueError("concatenate needs at least one dataset")
        data = {k: np.concatenate([getattr(p, k) for p in parts]) for k in _ARRAYS}
        return cls(**data, metadata=metadata if metadata is not None else parts[0].metadata)

    # ------------------------------------------------------------------ files
    def save(self, path) -> Path:
        """Write an ``.npz`` file (arrays + metadata as JSON text; no pickle), atomically."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_suffix(path.suffix + ".npz") if path.suffix else path.with_suffix(".npz")
        path.parent.mkdir(parents=True, exist_ok=True)
        meta = json.dumps({"format": _FORMAT, **self.metadata}, sort_keys=True)
        with atomic_open(path, "wb") as fh:
            np.savez_compressed(fh, metadata=np.asarray(meta),
                                **{k: getattr(self, k) for k in _ARRAYS})
        return path

    #: most bytes the arrays of a dataset file may decompress to (raise with max_bytes=)
    MAX_BYTES = 2 << 30

    @classmethod
    def load(cls, path, max_bytes: int | None = None) -> Dataset:
        """Read a file written by :meth:`save`; any bad file raises :class:`DatasetError`.

        A file whose arrays would decompress to more than ``max_bytes`` (default
        :attr:`MAX_BYTES`, 2 GiB) is refused before anything is decompressed.
        """
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"dataset file not found: {path}")
        if path.is_dir():
            raise DatasetError(f"{path}: is a directory, not a dataset .npz file")
        with path.open("rb") as fh:
            head = fh.read(4)
        if head[:2] != b"PK":
            raise DatasetError(f"{path}: not a spnkit_dgsm dataset (expected an .npz archive "
                               f"written by Dataset.save; the file starts with {head!r})")
        limit = cls.MAX_BYTES if max_bytes is None else int(max_bytes)
        try:
            with zipfile.ZipFile(path) as zf:
                total = sum(i.file_size for i in zf.infolist())
        except Exception as err:  # noqa: BLE001 - BadZipFile, EOF: a corrupt file
            raise DatasetError(f"{path}: corrupt or truncated dataset ({type(err).__name__}: "
                               f"{err})") from None
        if total > limit:
            raise DatasetError(f"{path}: the arrays would decompress to {total:,} bytes, over "
                               f"the limit of {limit:,}; raise it with "
                               "Dataset.load(..., max_bytes=...)")
        try:
            with np.load(path, allow_pickle=False) as z:
                missing = [k for k in ("metadata", "polar") if k not in z.files]
                if missing:
                    raise DatasetError(f"{path}: not a spnkit_dgsm dataset (missing {missing})")
                meta = json.loads(str(z["metadata"]))
                data = {k: z[k] for k in _ARRAYS if k in z.files}
        except DatasetError:
            raise
        except Exception as err:  # noqa: BLE001 - BadZipFile, zlib, EOF, JSON: a corrupt file
            raise DatasetError(f"{path}: corrupt or truncated dataset ({type(err).__name__}: "
                               f"{err})") from None
        if not isinstance(meta, dict) or meta.pop("format", None) != _FORMAT:
            raise DatasetError(f"{path}: unsupported dataset format (expected {_FORMAT})")
        try:
            return cls(**data, metadata=meta)
        except (ValueError, TypeError) as err:
            raise DatasetError(f"{path}: inconsistent dataset arrays ({err})") from None

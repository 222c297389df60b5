"""``spnkit-dgsm`` sub-commands for the model: ``reproduce``, ``train`` and ``task``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["add_commands"]


def add_commands(subparsers) -> None:
    """Register ``reproduce``, ``train`` and ``task`` on the spnkit-dgsm parser."""
    from .reproduce import add_command as add_reproduce

    add_reproduce(subparsers)

    p = subparsers.add_parser("train", help="train a DGSM on a dataset file and save it")
    p.add_argument("--data", help="dataset .npz (default: the simulated building)")
    p.add_argument("--out", required=True, help="model file to write")
    p.add_argument("--exclude-floor", type=int, action="append", default=[],
                   help="leave this floor out of training (repeatable)")
    p.add_argument("--max-iter", type=int, default=None)
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=_train, outputs={"out": "file"})

    p = subparsers.add_parser(
        "task",
        help="run a registered DGSM task (classify, novelty, generate, complete, baselines)",
    )
    p.add_argument("name", help="task name, e.g. classify (the 'dgsm.' prefix is optional)")
    p.add_argument("--model", help="model file written by 'spnkit-dgsm train'")
    p.add_argument("--data", help="dataset .npz (default: the simulated building)")
    p.add_argument("--floor", type=int, action="append", default=None,
                   help="use only places on this floor (repeatable)")
    p.add_argument("--option", "-o", action="append", default=[], metavar="KEY=VALUE",
                   help="task option (repeatable), e.g. -o quantile=0.1")
    p.add_argument("--out", help="write the result here (.json summary, .npz arrays)")
    p.set_defaults(func=_task, outputs={"out": "file"})


def _dataset(path: str | None):
    from .data import Dataset, default_dataset

    return default_dataset(progress=True) if path is None else Dataset.load(path)


def _train(args: argparse.Namespace) -> int:
    from .model import DGSM, em_iteration_cap

    ds = _dataset(args.data)
    keep = ds.known_mask() & ~np.isin(ds.floor, args.exclude_floor)
    train = ds.subset(keep)
    params: dict[str, Any] = {"seed": args.seed, "verbose": True}
    if args.max_iter is not None:
        params.update(em_iteration_cap(args.max_iter))
    model = DGSM(**params).fit(train.polar, train.label)
    model.save(args.out)
    em = (f"{model.n_hard_iter_} hard-EM + {len(model.history_) - 1 - model.n_hard_iter_} soft-EM"
          if model.architecture_ == "dense" else f"{len(model.history_)} soft-EM (per member)")
    print(f"trained on {len(train)} places ({', '.join(model.classes_)}); "
          f"{model.architecture_} architecture, {em} iterations; saved {args.out}")
    return 0


def _parse_option(text: str) -> tuple[str, Any]:
    if "=" not in text:
        raise ValueError(f"--option: expected KEY=VALUE, got {text!r}")
    key, raw = text.split("=", 1)
    try:
        value = json.loads(raw)
    except json.JSONDecodeError:
        value = raw
    return key.strip(), value


def _flatten_arrays(obj: Any, prefix: str = "") -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    if isinstance(obj, dict):
        for k, v in obj.items():
            out.update(_flatten_arrays(v, f"{prefix}{k}."))
    elif isinstance(obj, np.ndarray):
        out[prefix[:-1]] = obj
    return out


def _atomic_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    from spnkit.io import atomic_open

    with atomic_open(path, "wb") as fh:
        np.savez_compressed(fh, **{k: np.asarray(v) for k, v in arrays.items()
                                   if np.asarray(v).dtype != object})


def _atomic_text(path: Path, text: str) -> None:
    from .report import _atomic_write_text

    _atomic_write_text(path, text)


def _task(args: argparse.Namespace) -> int:
    from spnkit.plugins import get_registry

    from .model import DGSM

    reg = get_registry()
    name = args.name if args.name.startswith("dgsm.") else f"dgsm.{args.name}"
    if name not in reg.tasks:
        known = sorted(t for t in reg.tasks if t.startswith("dgsm."))
        raise ValueError(f"unknown task {args.name!r}; registered DGSM tasks: {known}")
    if args.model is None and name != "dgsm.baselines":  # before simulating the building
        raise ValueError(f"task {name} needs --model (train one with 'spnkit-dgsm train')")
    model = DGSM.load(args.model) if args.model else None
    options = dict(_parse_option(o) for o in args.option)
    data = _dataset(args.data)
    if args.floor is not None and name != "dgsm.baselines":
        data = data.subset(np.isin(data.floor, args.floor))
    result = reg.tasks[name](model, data, **options)
    from .report import to_jsonable

    text = json.dumps(to_jsonable(result, max_array=16), indent=1, default=str)
    if args.out:
        out = Path(args.out)
        if out.suffix == ".npz":
            _atomic_npz(out, _flatten_arrays(result))
        else:
            _atomic_text(out, text)
        print(f"wrote {out}")
    else:
        print(text)
    return 0

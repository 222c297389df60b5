"""The main job: reproduce the paper's experiments and write the report.

``spnkit-dgsm reproduce`` runs the leave-one-floor-out protocol of
:mod:`spnkit_dgsm.experiment` on the embedded simulated building (cached after the
first run) or, with ``--data DIR``, on real floors given as ROS maps + places CSV,
and writes ``report/report.md``, ``report/report.html``, ``report/results.json`` and
figures.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path
from typing import Any

import spnkit.precompile

__all__ = ["add_command", "reproduce"]


def _load_real_floors(data_dir: Path, label_map: Path | None):
    """Every floor of ``data_dir``: flat ``*.yaml`` + CSV, or one folder per floor."""
    from .data.sources import load_floors

    mapping = None
    if label_map is not None:
        mapping = json.loads(Path(label_map).read_text())
    return load_floors(data_dir, mapping)


def reproduce(
    out_dir: str | Path = "report",
    *,
    quick: bool = False,
    data: str | Path | None = None,
    label_map: str | Path | None = None,
    seed: int = 0,
    baselines: bool = True,
    cache_dir: str | Path | None = None,
    max_iter: int | None = None,
    progress: bool = True,
    gan: bool = False,
    turned: bool = True,
    paper_row: bool | None = None,
) -> dict[str, Any]:
    """Run the protocol and write the report; returns the summary dict.

    ``turned``: also the "turned frames" table (simulated data only: the same building
    with turned floor frames); ``paper_row``: also DGSM.paper() on every fold (None:
    yes, except with ``quick``, a smoke test whose time the paper's hard EM would
    double).
    """
    # the query kernels compile in subprocesses meanwhile (a cold cache: see
    # spnkit.precompile); the first query waits for them
    spnkit.precompile.precompile(background=True)
    if paper_row is None:
        paper_row = not quick
    from .data import default_dataset
    from .experiment import ProtocolOptions, run_protocol, run_turned_frames
    from .model import em_iteration_cap
    from .report import write_report

    t0 = time.perf_counter()
    if data is None:
        dataset = default_dataset(cache_dir=cache_dir, quick=quick, progress=progress)
        source = "simulated office building (embedded default data)"
    else:
        dataset = _load_real_floors(Path(data), Path(label_map) if label_map else None)
        source = f"real floors from {data}"
    t_data = time.perf_counter() - t0
    params: dict[str, Any] = {}
    if max_iter is not None:
        params.update(em_iteration_cap(max_iter))
    opts = ProtocolOptions(
        seed=seed, quick=quick, baselines=baselines, model_params=params, progress=progress,
        gan=gan, paper_row=paper_row,
    )
    from .semantic_map.report_maps import ReportMaps

    maps = ReportMaps(out_dir, dataset)  # per-floor semantic maps, linked from the report
    summary = run_protocol(dataset, opts, on_fold=maps.on_fold)
    maps.name_folds(summary)
    if turned and data is None:
        turned_ds = default_dataset(cache_dir=cache_dir, quick=quick, progress=progress,
                                    floor_turns=opts.turned_floor_turns)
        if quick:
            opts.turned_folds = 1
        summary["turned"] = run_turned_frames(turned_ds, opts)
    counts = {}
    for lab in dataset.label:
        counts[str(lab)] = counts.get(str(lab), 0) + 1
    context = {
        "data": source,
        "places per class": ", ".join(f"{k}: {v}" for k, v in sorted(counts.items())),
        "floors": len({int(f) for f in dataset.floor}),
        "data preparation": f"{t_data:.1f} s (cached after the first run)",
        "mode": "quick" if quick else "full",
        "seed": seed,
        "machine": f"{platform.machine()}, Python {platform.python_version()}",
    }
    path = write_report(summary, out_dir, context)
    maps.link()
    summary["report_path"] = str(path)
    return summary


def add_command(subparsers) -> None:
    """Register ``reproduce`` on an argparse sub-parser collection."""
    p = subparsers.add_parser(
        "reproduce",
        help="run the paper's experiments (4 leave-one-floor-out folds) and write report/",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", default="report", help="report directory (default: report)")
    p.add_argument("--quick", action="store_true", help="small, fast run (under 2 minutes)")
    p.add_argument("--data", help="directory of real floors: ROS map YAML + places CSV per floor")
    p.add_argument("--label-map", help="JSON mapping your label strings to model classes")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-iter", type=int, default=None, help="EM iterations cap (hard EM of the dense "
                   "architecture, soft EM of every mixture member)")
    p.add_argument("--no-baselines", action="store_true", help="DGSM only")
    p.add_argument("--with-gan", action="store_true",
                   help="also train the DCGAN completion baseline (plugins/spnkit-dcgan, needs "
                        "torch==2.13.0; reduced width 16; adds several minutes per fold)")
    p.add_argument("--cache-dir", help="where the simulated data set is cached")
    p.add_argument("--no-turned", action="store_true",
                   help="skip the turned-frames robustness table (simulated data only)")
    rows = p.add_mutually_exclusive_group()
    rows.add_argument("--no-paper-row", dest="paper_row", action="store_false", default=None,
                      help="skip the DGSM (paper settings) rows (one more DGSM fit per fold; "
                           "the default with --quick)")
    rows.add_argument("--paper-row", dest="paper_row", action="store_true", default=None,
                      help="run the DGSM (paper settings) rows also with --quick")
    p.set_defaults(func=_run_cli)


def _run_cli(args) -> int:
    summary = reproduce(
        args.out,
        quick=args.quick,
        data=args.data,
        label_map=args.label_map,
        seed=args.seed,
        baselines=not args.no_baselines,
        cache_dir=args.cache_dir,
        max_iter=args.max_iter,
        progress=True,
        gan=args.with_gan,
        turned=not args.no_turned,
        paper_row=args.paper_row,
    )
    cls = summary["classification"]["DGSM"]
    print(f"DGSM classification rate: {100 * cls[0]:.1f} ± {100 * cls[1]:.1f} %")
    nov = summary["novelty"]["DGSM"]
    print(f"DGSM novelty AUC: {nov[0]:.3f}")
    cmp_ = summary["completion"]["DGSM"]
    print(f"DGSM completion: {100 * cmp_[0]:.1f} ± {100 * cmp_[1]:.1f} % of masked cells")
    print(f"report: {summary['report_path']}")
    return 0

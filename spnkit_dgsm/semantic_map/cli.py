"""``spnkit-dgsm map``: label every place of a floor and write the semantic map + viewer."""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["add_commands"]

_DESCRIPTION = """\
Label a floor with a trained DGSM and write into --out: semantic_map.png (occupancy map,
places coloured by their most probable class, opacity = its probability, novel places
crossed), places.csv and places.geojson (map frame, metres), summary.json (rates and
confusion when the input has true labels) and index.html (interactive viewer, works
offline). Inputs: a ROS map with a places CSV (x,y[,theta],label) or a trajectory CSV
(x,y[,theta][,label]); a ROS bag or CARMEN log; a directory of floors (--data); or
--simulate (a floor of a simulated building never used for training).
"""


def add_commands(subparsers) -> None:
    """Register ``map`` on the spnkit-dgsm parser."""
    p = subparsers.add_parser("map", help="semantic map of a floor: PNG, CSV, GeoJSON, viewer",
                              description=_DESCRIPTION,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--model", required=True, help="model file written by 'spnkit-dgsm train'")
    p.add_argument("--out", required=True, help="output directory")
    src = p.add_argument_group("input (one of)")
    src.add_argument("--map", help="ROS map YAML (with --places or --trajectory)")
    src.add_argument("--places", help="places CSV: x,y[,theta],label (label may be empty)")
    src.add_argument("--trajectory", help="poses CSV: x,y[,theta][,label], in driving order")
    src.add_argument("--bag", help="ROS 1 .bag or ROS 2 bag directory with scans and poses")
    src.add_argument("--log", help="CARMEN log (FLASER lines)")
    src.add_argument("--data", help="directory of floors (flat floorN.yaml + floorN.csv, or one "
                                    "folder per floor with map.yaml and its places CSV)")
    src.add_argument("--simulate", action="store_true",
                     help="a floor of a simulated building (seed 2: neither the default training "
                          "building, seed 0, nor the development one, seed 1)")
    p.add_argument("--label-map", help="JSON/YAML mapping your labels to model classes")
    p.add_argument("--rooms", help="room outlines JSON labelling bag/log poses")
    p.add_argument("--spacing", type=float, default=0.5,
                   help="metres of travel between labelled poses (trajectory, bag, log)")
    p.add_argument("--smooth", type=int, default=1, metavar="K",
                   help="average the posterior over the last K poses (default 1: none)")
    p.add_argument("--completions", type=int, default=300, metavar="N",
                   help="precompute the viewer's completions (each of the 8 views masked) for at "
                        "most N places, evenly spread (default 300; -1: all)")
    p.add_argument("--novelty-quantile", type=float, default=0.05,
                   help="novel if log P(x) is below this quantile of the training log P(x)")
    p.add_argument("--seed", type=int, default=2, help="--simulate: building seed (default 2)")
    p.add_argument("--floor", type=int, default=0, help="--simulate: floor index (default 0)")
    p.add_argument("--floors", type=int, default=1, help="--simulate: floors in the building")
    p.add_argument("--name", help="floor name shown on the map (default: from the file names)")
    p.add_argument("--scan-topic")
    p.add_argument("--pose-topic", help="nav_msgs/Odometry topic, or 'tf'")
    p.set_defaults(func=_run)


def _inputs(args) -> list:
    from . import inputs

    chosen = [k for k in ("places", "trajectory", "bag", "log", "data") if getattr(args, k)]
    chosen += ["simulate"] if args.simulate else []
    if len(chosen) != 1:
        raise ValueError("expected exactly one input: --map with --places or --trajectory, "
                         f"--bag, --log, --data or --simulate; got {chosen or 'none'}")
    kind = chosen[0]
    if kind in ("places", "trajectory") and not args.map:
        raise ValueError(f"--{kind} needs --map (the ROS map YAML the positions refer to)")
    if args.map and kind not in ("places", "trajectory"):
        raise ValueError(f"--map goes with --places or --trajectory, not --{kind}")
    if kind == "places":
        return [inputs.from_map_places(args.map, args.places, args.label_map, args.name)]
    if kind == "trajectory":
        return [inputs.from_map_trajectory(args.map, args.trajectory, args.spacing,
                                           args.label_map, args.name)]
    if kind in ("bag", "log"):
        opts = {k: v for k, v in (("scan_topic", args.scan_topic),
                                  ("pose_topic", args.pose_topic)) if v}
        path = args.bag or args.log
        return [inputs.from_log_file(path, "bag" if kind == "bag" else "carmen", args.spacing,
                                     args.rooms, args.label_map, name=args.name, **opts)]
    if kind == "data":
        return inputs.from_data_dir(args.data, args.label_map)
    return [inputs.from_simulation(args.seed, args.floor, args.floors)]


def _print(smap, written) -> None:
    ev = smap.evaluation()
    print(f"{smap.input.name}: {len(smap.input.x)} places, {int(smap.novel.sum())} novel "
          f"(log P(x) < {smap.threshold:.1f})")
    if "rate" in ev:
        line = f"  classification rate {100 * ev['rate']:.1f}% per pose"
        if "smoothed_rate" in ev:
            line += f", {100 * ev['smoothed_rate']:.1f}% smoothed (k = {smap.options.smooth})"
        print(line + f" over {ev['n_known']} labelled places")
    if "novel_flagged_novel" in ev:
        print(f"  novel-class places flagged novel: {100 * ev['novel_flagged_novel']:.0f}% "
              f"(known-class: {100 * ev['known_flagged_novel']:.0f}%)")
    print(f"  wrote {', '.join(p.name for p in written.values())} in {written['html'].parent}")


def _run(args: argparse.Namespace) -> int:
    from ..model import DGSM
    from . import MapOptions, build_semantic_map, check_writable, write_semantic_map

    out = check_writable(args.out)
    if not Path(args.model).exists():
        raise FileNotFoundError(f"--model {args.model}: model file not found (train one with "
                                "'spnkit-dgsm train --out model.spn')")
    opts = MapOptions(smooth=args.smooth, novelty_quantile=args.novelty_quantile,
                      completions=None if args.completions < 0 else args.completions)
    opts.check()
    model = DGSM.load(args.model)
    floors = _inputs(args)
    for inp in floors:
        target = out if len(floors) == 1 else check_writable(out / _slug(inp.name))
        smap = build_semantic_map(model, inp, opts)
        _print(smap, write_semantic_map(smap, target))
    if len(floors) > 1:
        from .viewer import write_index

        print(f"index of the floors: {write_index(out, [(f.name, _slug(f.name)) for f in floors])}")
    return 0


def _slug(name: str) -> str:
    keep = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in name.strip())
    return keep.strip("._") or "floor"

"""``spnkit-dgsm data`` subcommands: simulate, from-map, from-log, show."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

__all__ = ["add_commands", "example_index", "write_figures"]


def add_commands(subparsers) -> None:
    """Add ``data`` and its subcommands to an argparse subparsers object."""
    data = subparsers.add_parser("data", help="simulate or load place datasets, draw samples")
    sub = data.add_subparsers(dest="data_command", metavar="SUBCOMMAND")
    data.set_defaults(func=lambda a: (data.print_help(), 1)[1])

    p = sub.add_parser("simulate", help="simulate the office building; write maps, data, figures")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--floors", type=int, default=4)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--image-format", choices=("pgm", "png"), default="pgm")
    p.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                   help="simulator option (JSON value), e.g. place_step=0.3; repeatable")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.set_defaults(func=_simulate, outputs={"out": "dir"})

    p = sub.add_parser("from-map", help="dataset from a ROS map (YAML + image) and a places CSV")
    p.add_argument("map_yaml")
    p.add_argument("places_csv")
    p.add_argument("--out", required=True, help="dataset file (.npz)")
    p.add_argument("--label-map", help="JSON/YAML file mapping your labels to model classes")
    p.add_argument("--floor", type=int, default=0)
    p.set_defaults(func=_from_map, outputs={"out": "file"})

    p = sub.add_parser("from-log", help="dataset along a CARMEN log or ROS bag trajectory")
    p.add_argument("log")
    p.add_argument("--out", required=True, help="dataset file (.npz)")
    p.add_argument("--rooms", help="room outlines JSON to label the places")
    p.add_argument("--label-map", help="JSON/YAML file mapping room categories to classes")
    p.add_argument("--format", choices=("auto", "carmen", "bag"), default="auto")
    p.add_argument("--place-step", type=float, default=0.5, help="metres between places")
    p.add_argument("--resolution", type=float, default=0.05)
    p.add_argument("--scan-topic")
    p.add_argument("--pose-topic", help="nav_msgs/Odometry topic, or 'tf'")
    p.add_argument("--fixed-frame", default="odom")
    p.add_argument("--map-out", help="also write the built map as ROS YAML + PGM here")
    p.set_defaults(func=_from_log, outputs={"out": "file", "map_out": "file"})

    p = sub.add_parser("show", help="summarise a dataset and draw one sample")
    p.add_argument("dataset")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--index", type=int)
    g.add_argument("--label", help="draw a typical sample of this class")
    p.add_argument("--out", help="PNG path for the figure")
    p.set_defaults(func=_show, outputs={"out": "file"})


def _parse_options(items: list[str]) -> dict:
    out = {}
    for item in items:
        if "=" not in item:
            raise ValueError(f"--option expects KEY=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        try:
            out[k.strip()] = json.loads(v)
        except json.JSONDecodeError:
            out[k.strip()] = v
    return out


def _summary(ds) -> str:
    floors = sorted(set(ds.floor.tolist()))
    labels = sorted(set(ds.label.tolist()))
    w = max([len(s) for s in labels] + [8])
    lines = [f"{'class':<{w}} " + " ".join(f"floor{f:>2}" for f in floors) + "   total"]
    for lab in labels:
        c = [int(((ds.label == lab) & (ds.floor == f)).sum()) for f in floors]
        lines.append(f"{lab or '(none)':<{w}} " + " ".join(f"{v:>7}" for v in c) +
                     f" {sum(c):>7}")
    frac = [float((ds.polar == k).mean()) for k in range(3)] if len(ds) else [0, 0, 0]
    lines.append(f"{len(ds)} places; polar cells unknown {frac[0]:.1%}, empty {frac[1]:.1%}, "
                 f"occupied {frac[2]:.1%}")
    return "\n".join(lines)


def example_index(ds, label: str) -> int:
    """A typical place of a class: the one whose polar grid is closest to the class mean."""
    idx = np.nonzero(ds.label == label)[0]
    if idx.size == 0:
        raise ValueError(f"no place labelled {label!r}; labels: {sorted(set(ds.label.tolist()))}")
    onehot = np.eye(3)[ds.polar[idx].reshape(len(idx), -1)].reshape(len(idx), -1)
    d = ((onehot - onehot.mean(0)) ** 2).sum(1)
    return int(idx[int(np.argmin(d))])


def write_figures(building, out_dir) -> list[Path]:
    """Floor maps with rooms/trajectory/places and one example figure per class."""
    from .plots import plot_floor, plot_sample, save_figure
    from .sources import floor_rooms

    out = Path(out_dir)
    paths = []
    for f in building.floors:
        rooms = [(r["category"], r["polygon"]) for r in floor_rooms(f) if r["category"] != "other"]
        p = f.places
        ax = plot_floor(f.robot_map, rooms, f.trajectory,
                        np.column_stack([p["x"], p["y"]]) if len(p["x"]) else None, p["label"],
                        title=f"floor {f.index}: robot map, rooms, trajectory and places")
        paths.append(save_figure(ax.figure, out / "figures" / f"floor{f.index}.png"))
    ds = building.dataset
    for lab in sorted(set(ds.label.tolist())):
        i = example_index(ds, lab)
        paths.append(save_figure(plot_sample(ds, i), out / "figures" / f"example_{lab}.png"))
    return paths


def _simulate(args: argparse.Namespace) -> int:
    from .simulate import simulate_building
    from .sources import write_building

    opts = _parse_options(args.option)
    t0 = time.perf_counter()
    building = simulate_building(args.floors, args.seed, progress=True, **opts)
    t_sim = time.perf_counter() - t0
    written = write_building(building, args.out, args.image_format)
    if not args.no_figures:
        figs = write_figures(building, args.out)
        print(f"figures: {len(figs)} PNG files in {Path(args.out) / 'figures'}")
    print(_summary(building.dataset))
    print(f"simulated in {t_sim:.1f} s; dataset: {written['dataset'][0]}")
    return 0


def _from_map(args: argparse.Namespace) -> int:
    from .sources import from_ros_map

    ds = from_ros_map(args.map_yaml, args.places_csv, label_map=args.label_map, floor=args.floor)
    path = ds.save(args.out)
    print(_summary(ds))
    print(f"wrote {path}")
    return 0


def _from_log(args: argparse.Namespace) -> int:
    from .logs import from_log, map_from_scans, read_bag, read_carmen
    from .rosmap import write_ros_map

    bag_opts = {}
    if args.scan_topic:
        bag_opts["scan_topic"] = args.scan_topic
    if args.pose_topic:
        bag_opts["pose_topic"] = args.pose_topic
    if args.fixed_frame != "odom":
        bag_opts["fixed_frame"] = args.fixed_frame
    ds = from_log(args.log, rooms_json=args.rooms, label_map=args.label_map, fmt=args.format,
                  resolution=args.resolution, place_step=args.place_step, **bag_opts)
    path = ds.save(args.out)
    if args.map_out:
        fmt = ds.metadata["format"]
        scans = read_bag(args.log, **bag_opts) if fmt == "bag" else read_carmen(args.log)
        write_ros_map(map_from_scans(scans, args.resolution), args.map_out)
    print(_summary(ds))
    print(f"wrote {path}")
    return 0


def _show(args: argparse.Namespace) -> int:
    from .dataset import Dataset
    from .plots import plot_sample, save_figure

    ds = Dataset.load(args.dataset)
    print(_summary(ds))
    if args.index is None and args.label is None and not args.out:
        return 0
    if args.label is not None:
        i = example_index(ds, args.label)
    else:
        i = 0 if args.index is None else args.index
        if not 0 <= i < len(ds):
            raise ValueError(f"--index must be in [0, {len(ds)}), got {i}")
    out = Path(args.out or f"sample_{i}.png")
    save_figure(plot_sample(ds, i), out)
    print(f"place {i} ({ds.label[i]}): figure {out}")
    return 0

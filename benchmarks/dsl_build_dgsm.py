"""Build the DGSM network from spnkit_dgsm/configs/dgsm.toml and print counts and times.

Run: python benchmarks/dsl_build_dgsm.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import time
import warnings


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    t0 = time.perf_counter()
    import spnkit
    from spnkit.dsl import load_config, structure_counts
    from spnkit.plugins import get_registry
    from spnkit_dgsm.plugin import dgsm_config_path

    get_registry()
    t1 = time.perf_counter()
    spec = load_config(dgsm_config_path())
    times = []
    for i in range(args.repeat):
        t = time.perf_counter()
        net = spec.build(seed=i)
        times.append(time.perf_counter() - t)
    t = time.perf_counter()
    spnkit.validate(net.root)
    t_val = time.perf_counter() - t
    body = structure_counts(spnkit.Sum(list(net.class_blocks)))
    print(f"import + plugin registry: {t1 - t0:.2f} s")
    print(f"build (seeds 0..{args.repeat - 1}): " + ", ".join(f"{x:.2f}" for x in times) + " s")
    print(f"validate: {t_val:.2f} s")
    print(f"full network (with class indicators): {net.counts()}")
    print(f"without the class root's indicators/products: {body}")


if __name__ == "__main__":
    main()

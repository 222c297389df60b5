"""The third-party package plugins/spnkit-binomial, installed for real, extends the DSL.

A session fixture pip-installs it (editable, no dependencies) into the running
environment unless it is installed already; the checks then run in a fresh
interpreter so the entry point is discovered exactly as for a user.
"""

import json
import subprocess
import sys
import textwrap
from importlib import metadata
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[2] / "plugins" / "spnkit-binomial"


def _installed() -> bool:
    try:
        metadata.distribution("spnkit-binomial")
        return True
    except metadata.PackageNotFoundError:
        return False


@pytest.fixture(scope="session")
def binomial_plugin():
    if not _installed():
        base = [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "-e", str(PKG)]
        # Without build isolation first (offline, uses the environment's setuptools);
        # fall back to pip's isolated build when that setuptools cannot build editables.
        out = subprocess.run(check=False, args=base[:5] + ["--no-build-isolation"] + base[5:],
                             capture_output=True, text=True, timeout=300)
        if out.returncode != 0:
            out = subprocess.run(check=False, args=base, capture_output=True, text=True, timeout=600)
        if out.returncode != 0:
            pytest.fail(f"could not install {PKG}:\n{out.stdout}\n{out.stderr}")
    return PKG


CONFIG = """
name = "counts"
[variables.counts]
count = 3
leaf = "binomial"
trials = 2
components = 2

[[blocks]]
name = "mix"
over = "counts"
generator = { kind = "dense", mixtures = 2, input_mixtures = 2 }
"""

SCRIPT = textwrap.dedent("""
    import itertools, json, sys, warnings
    import numpy as np
    warnings.simplefilter("ignore")
    import spnkit
    from spnkit.dsl import build
    from spnkit.plugins import get_registry
    from spnkit.testing import naive_joint

    reg = get_registry()
    net = build(sys.argv[1], seed=0)
    spnkit.validate(net.root)
    kinds = sorted({n.kind for n in spnkit.topological_order(net.root) if not n.children})
    states, probs = naive_joint(net.root)
    compiled = spnkit.compile(net.root)
    ll = compiled.log_likelihood(states)
    print(json.dumps({
        "plugin": reg.leaf_kinds["binomial"].plugin,
        "module": reg.plugins["binomial"].module,
        "kinds": kinds, "num_states": net.num_states, "n_states": len(states),
        "naive_total": float(probs.sum()),
        "max_abs_diff": float(np.max(np.abs(np.exp(ll) - probs))),
    }))
""")


def test_installed_plugin_adds_a_leaf_kind_usable_from_a_config_file(binomial_plugin, tmp_path):
    cfg = tmp_path / "counts.toml"
    cfg.write_text(CONFIG)
    out = subprocess.run(check=False, args=[sys.executable, "-c", SCRIPT, str(cfg)], capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["plugin"] == "binomial" and got["module"] == "spnkit_binomial.plugin"
    assert got["kinds"] == ["binomial"] and got["num_states"] == [3, 3, 3]
    assert got["n_states"] == 27
    assert got["naive_total"] == pytest.approx(1.0, abs=1e-12)
    assert got["max_abs_diff"] < 1e-5


def test_spnkit_plugins_command_lists_the_installed_plugin(binomial_plugin):
    code = "from spnkit.cli_plugins import main; raise SystemExit(main(['plugins', '--json']))"
    out = subprocess.run(check=False, args=[sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    plugins = {p["name"]: p for p in json.loads(out.stdout)}
    assert plugins["binomial"]["status"] == "ok"
    assert plugins["binomial"]["registered"] == {"leaf_kinds": ["binomial"]}
    assert plugins["builtins"]["registered"]["generators"] == [
        "dense", "explicit", "naive_bayes", "ratspn"]

"""The spnkit-dcgan plugin: packaging, hook registration, a tiny train + completion."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

PLUGIN_DIR = Path(__file__).resolve().parents[2] / "plugins" / "spnkit-dcgan"


@pytest.fixture(scope="module")
def dcgan_module():
    """Import spnkit_dcgan, installed or from the source tree."""
    try:
        import spnkit_dcgan
    except ImportError:
        sys.path.insert(0, str(PLUGIN_DIR))
        import spnkit_dcgan
    return spnkit_dcgan


def test_package_declares_the_spnkit_entry_point_and_pins_cpu_torch():
    tomllib = pytest.importorskip("tomllib", reason="tomllib needs Python 3.11+")
    meta = tomllib.loads((PLUGIN_DIR / "pyproject.toml").read_text())
    assert meta["project"]["entry-points"]["spnkit"]["dcgan"] == "spnkit_dcgan.plugin"
    assert meta["project"]["optional-dependencies"]["torch"] == ["torch==2.13.0"]
    assert not any(d.startswith("torch") for d in meta["project"]["dependencies"])


def test_plugin_registers_only_when_torch_is_importable(dcgan_module, monkeypatch):
    import spnkit_dcgan.plugin as dcgan_plugin

    from spnkit.plugins import make_registry
    from spnkit_dgsm.baselines import plugin as builtin
    from spnkit_dgsm.baselines.registry import completion_baselines

    def registry():
        return make_registry(
            [("dgsm_baselines", builtin), ("dcgan", dcgan_plugin)], load_entry_points=False
        )

    monkeypatch.setattr(dcgan_plugin, "torch_available", lambda: False)
    assert "dcgan" not in completion_baselines(registry())
    monkeypatch.setattr(dcgan_plugin, "torch_available", lambda: True)
    table = completion_baselines(registry())
    assert table["dcgan"].plugin == "dcgan"
    assert table["dcgan"].representations == ("cartesian",)
    assert table["dcgan"].slow


def test_tiny_gan_trains_and_completes_without_touching_known_cells(dcgan_module):
    torch = pytest.importorskip(
        "torch", reason="PyTorch is not installed (optional: pip install torch==2.13.0)"
    )
    torch.set_num_threads(1)
    from spnkit_dcgan.model import Discriminator, Generator

    from spnkit_dgsm.baselines import apply_mask, check_completion, make_edge_square_masks
    from spnkit_dgsm.baselines.toy import toy_dataset

    # the paper's layer sizes
    d = Discriminator()
    shapes = []
    h = torch.zeros(2, 1, 36, 36)
    for layer in d.features:
        h = layer(h)
        if isinstance(layer, torch.nn.Conv2d):
            shapes.append(tuple(h.shape[1:]))
    assert shapes == [(64, 18, 18), (128, 9, 9), (256, 5, 5)]
    assert Generator().eval()(torch.zeros(3, 100)).shape == (3, 1, 36, 36)

    ds = toy_dataset(8, floors=(1,), seed=0)
    model = dcgan_module.DCGANCompletion(
        width=8, epochs=2, batch_size=16, steps=5, lambdas=(0.0, 0.1), n_val=4, seed=0
    )
    model.fit(ds.cartesian)
    assert len(model.history_) == 2 and np.isfinite(model.history_[-1]["d_loss"])
    assert model.lambda_ in (0.0, 0.1)
    test = ds.cartesian[:5]
    masks = make_edge_square_masks(5, seed=0)
    masked = apply_mask(test, masks)
    filled = model.complete(masked)
    check_completion(masked, filled)
    assert np.array_equal(filled[~masks], test[~masks])
    assert model.sample(2).shape == (2, 36, 36)
    with pytest.raises(ValueError, match="36"):
        model.complete(np.zeros((1, 21, 56), dtype=np.int8))

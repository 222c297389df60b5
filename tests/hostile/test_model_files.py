"""Hostile model files: only ModelFileError, with the file name, and bounded memory."""

import io
import json
import subprocess
import sys
import zipfile

import numpy as np
import pytest

import spnkit
from spnkit import Categorical, Indicator, ModelFileError, Product, Sum

from ._cap import run_capped


@pytest.fixture
def model(tmp_path):
    a = Sum([Indicator(0, 0, 2), Indicator(0, 1, 2)], [0.3, 0.7])
    b = Categorical(1, [0.2, 0.8])
    net = spnkit.compile(Sum([Product([a, b]), Product([a, Categorical(1, [0.5, 0.5])])],
                             [0.4, 0.6]))
    path = tmp_path / "m.spn"
    net.save(path, metadata={"classes": ["a", "b"]})
    return path


def _parts(path):
    with zipfile.ZipFile(path) as zf:
        doc = json.loads(zf.read("model.json"))
        with np.load(io.BytesIO(zf.read("arrays.npz"))) as z:
            arrays = {k: z[k] for k in z.files}
    return doc, arrays


def _write(path, doc, arrays=None, raw_npz=None):
    if raw_npz is None:
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        raw_npz = buf.getvalue()
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("model.json", json.dumps(doc))
        zf.writestr("arrays.npz", raw_npz)
    return path


def test_every_flipped_byte_gives_model_file_error_or_loads(model):
    data = model.read_bytes()
    bad = model.with_name("bad.spn")
    others = []
    for i in range(0, len(data), max(1, len(data) // 600)):
        flipped = bytearray(data)
        flipped[i] ^= 0xFF
        bad.write_bytes(bytes(flipped))
        try:
            spnkit.load(bad)
        except ModelFileError as exc:
            assert "bad.spn" in str(exc)
        except Exception as exc:  # noqa: BLE001 - the point of the test
            others.append((i, f"{type(exc).__name__}: {exc}"))
    assert others == []


def test_every_truncation_gives_model_file_error(model):
    data = model.read_bytes()
    bad = model.with_name("cut.spn")
    for n in range(0, len(data), max(1, len(data) // 200)):
        bad.write_bytes(data[:n])
        with pytest.raises(ModelFileError, match="cut.spn"):
            spnkit.load(bad)


@pytest.mark.parametrize("meta", [[1, 2], "text", 3])
def test_non_dict_metadata(model, meta):
    doc, arrays = _parts(model)
    doc["metadata"] = meta
    with pytest.raises(ModelFileError, match=r"m\.spn: corrupt model file \(metadata: expected "
                                             "a JSON object"):
        spnkit.load(_write(model, doc, arrays))


@pytest.mark.parametrize("var", [10**8, 2**40])
def test_leaf_variable_beyond_declared_count(model, var):
    doc, arrays = _parts(model)
    arrays["leaf_var"] = np.where(arrays["kind"] <= 1, np.int64(var),
                                  arrays["leaf_var"].astype(np.int64))
    with pytest.raises(ModelFileError, match=rf"variable {var}; the file declares 2 "
                                             r"variables, indices 0\.\.1"):
        spnkit.load(_write(model, doc, arrays))


@pytest.mark.parametrize(("key", "value", "limit"), [
    ("num_vars", 10**8, "max_variables"), ("num_vars", 2**40, "max_variables"),
    ("num_nodes", 10**9, "max_nodes"), ("num_edges", 10**10, "max_edges"),
])
def test_declared_sizes_over_the_limits(model, key, value, limit):
    doc, arrays = _parts(model)
    doc[key] = value
    with pytest.raises(ModelFileError, match=rf"m\.spn: the file declares {value:,} .*over the "
                                             rf"limit {limit} = .*set_limits"):
        spnkit.load(_write(model, doc, arrays))


def _load_capped(path, cap_mb: int):
    """``spnkit.load(path)`` in a subprocess under an address-space cap; prints
    ``REFUSED <message>`` when the file is refused with ModelFileError."""
    return run_capped(f"""
    import spnkit
    try:
        spnkit.load({str(path)!r})
    except spnkit.ModelFileError as e:
        print("REFUSED", e)
    """, cap_mb=cap_mb)


def test_huge_variable_file_under_memory_cap(model):
    # the 1 KB file declaring and using 10**8 variables (850 MB before)
    doc, arrays = _parts(model)
    doc["num_vars"] = 10**8
    arrays["leaf_var"] = np.where(arrays["kind"] <= 1, 10**8 - 1, arrays["leaf_var"])
    _write(model, doc, arrays)
    proc = _load_capped(model, cap_mb=700)
    assert proc.returncode == 0, proc.stderr[-1500:]
    assert proc.stdout.startswith("REFUSED") and "max_variables" in proc.stdout


def test_decompression_bomb_refused_under_memory_cap(model, tmp_path):
    doc, _ = _parts(model)
    bomb = tmp_path / "bomb.spn"
    with zipfile.ZipFile(bomb, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("model.json", json.dumps(doc))
        with zf.open("arrays.npz", "w", force_zip64=True) as fh:
            chunk = bytes(1 << 20)
            for _ in range(760):  # 760 MB of zeros, < 1 MB on disk
                fh.write(chunk)
    assert bomb.stat().st_size < 2 << 20
    proc = _load_capped(bomb, cap_mb=600)
    assert proc.returncode == 0, proc.stderr[-1500:]
    assert "REFUSED" in proc.stdout and "would decompress to 796,917,760 bytes" in proc.stdout
    assert "bomb.spn" in proc.stdout


def test_cli_prints_one_line_for_a_corrupt_file(model):
    data = bytearray(model.read_bytes())
    data[len(data) // 3] ^= 0xFF
    model.write_bytes(bytes(data))
    for cmd, rc in (("info", 1), ("validate", 1)):
        proc = subprocess.run([sys.executable, "-m", "spnkit.cli", cmd, str(model)],
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == rc, proc.stderr
        assert "Traceback" not in proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and "m.spn" in lines[0]

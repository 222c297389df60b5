"""Model files: round trip, metadata, and clear errors for bad files."""

import io
import json
import zipfile

import numpy as np
import pytest

import spnkit as sk
from spnkit import ModelFileError
from spnkit.testing import naive_log_likelihood, random_evidence, random_spn


@pytest.fixture
def net():
    rng = np.random.default_rng(0)
    root = random_spn(rng, 5)  # mixed leaf types
    return sk.compile(root), root


def test_round_trip_preserves_layout_values_and_metadata(tmp_path, net):
    net, root = net
    w = np.random.default_rng(1).uniform(0.1, 1, net.weights.size)
    net.set_weights(w)
    net.metadata["classes"] = ["corridor", "office"]
    p = tmp_path / "m.spn"
    net.save(p, metadata={"trained_on": 3})
    back = sk.load(p)
    assert back.metadata == {"classes": ["corridor", "office"], "trained_on": 3}
    np.testing.assert_array_equal(back.child_idx, net.child_idx)
    np.testing.assert_allclose(back.weights, net.weights, rtol=1e-15)
    assert back.node_names == net.node_names
    X = random_evidence(root, np.random.default_rng(2), 20)
    np.testing.assert_allclose(back.log_likelihood(X), net.log_likelihood(X), rtol=1e-12)
    # and against the IR rebuilt with the new weights
    np.testing.assert_allclose(
        back.log_likelihood(X), naive_log_likelihood(net.to_ir(), X), atol=1e-4
    )


def test_save_is_atomic_and_leaves_no_temp_files(tmp_path, net):
    net, _ = net
    p = tmp_path / "m.spn"
    net.save(p)
    net.save(p)  # overwrite in place
    assert sorted(x.name for x in tmp_path.iterdir()) == ["m.spn"]


def test_metadata_must_be_json(tmp_path, net):
    with pytest.raises(ValueError, match="JSON"):
        net[0].save(tmp_path / "m.spn", metadata={"x": object()})


def _rewrite(src, dst, doc=None, arrays=None):
    with zipfile.ZipFile(src) as zf:
        d = json.loads(zf.read("model.json"))
        raw = zf.read("arrays.npz")
    if doc:
        d.update(doc)
    if arrays is not None:
        z = dict(np.load(io.BytesIO(raw)))
        z.update(arrays)
        b = io.BytesIO()
        np.savez(b, **z)
        raw = b.getvalue()
    with zipfile.ZipFile(dst, "w") as zf:
        zf.writestr("model.json", json.dumps(d))
        zf.writestr("arrays.npz", raw)


def test_truncated_file(tmp_path, net):
    p = tmp_path / "m.spn"
    net[0].save(p)
    data = p.read_bytes()
    (tmp_path / "t.spn").write_bytes(data[: len(data) // 2])
    with pytest.raises(ModelFileError, match="corrupt, truncated"):
        sk.load(tmp_path / "t.spn")


def test_foreign_files(tmp_path):
    (tmp_path / "a.spn").write_text("hello")
    with pytest.raises(ModelFileError, match="not a spnkit model file"):
        sk.load(tmp_path / "a.spn")
    with zipfile.ZipFile(tmp_path / "b.spn", "w") as zf:
        zf.writestr("other.txt", "x")
    with pytest.raises(ModelFileError, match="missing model.json"):
        sk.load(tmp_path / "b.spn")


def test_wrong_marker_and_newer_version(tmp_path, net):
    p = tmp_path / "m.spn"
    net[0].save(p)
    _rewrite(p, tmp_path / "f.spn", doc={"format": "something-else"})
    with pytest.raises(ModelFileError, match="not a spnkit model file"):
        sk.load(tmp_path / "f.spn")
    _rewrite(p, tmp_path / "v.spn", doc={"format_version": 99})
    with pytest.raises(ModelFileError, match="newer spnkit"):
        sk.load(tmp_path / "v.spn")


def test_inconsistent_or_invalid_content(tmp_path, net):
    p = tmp_path / "m.spn"
    net[0].save(p)
    _rewrite(p, tmp_path / "a.spn", arrays={"child_ptr": np.array([0, 1])})
    with pytest.raises(ModelFileError, match="inconsistent array shapes"):
        sk.load(tmp_path / "a.spn")
    w = np.load(io.BytesIO(zipfile.ZipFile(p).read("arrays.npz")))["sum_weights"].copy()
    w[0] = -1.0
    _rewrite(p, tmp_path / "b.spn", arrays={"sum_weights": w})
    with pytest.raises(ModelFileError, match="invalid network"):
        sk.load(tmp_path / "b.spn")


def test_missing_file_is_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError):
        sk.load(tmp_path / "nope.spn")


def test_no_pickle_in_arrays(tmp_path, net):
    p = tmp_path / "m.spn"
    net[0].save(p)
    with zipfile.ZipFile(p) as zf:
        z = np.load(io.BytesIO(zf.read("arrays.npz")), allow_pickle=False)
        assert all(z[k].dtype != object for k in z.files)

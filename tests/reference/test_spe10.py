"""SPE10 model 2 reader: shipped subset, full data (where available) and error messages."""

import os
from pathlib import Path

import numpy as np
import pytest

from meshless_plugin.io.spe10 import load_spe10_box, load_spe10_layer

# The full field (layers/layer_01.csv.gz ... layer_85.csv.gz) is where MESHLESS_SPE10_PATH points, if set.
FULL = Path(os.environ["MESHLESS_SPE10_PATH"]) if os.environ.get("MESHLESS_SPE10_PATH") else None
needs_full = pytest.mark.skipif(
    FULL is None or not (FULL / "layers" / "layer_01.csv.gz").is_file(),
    reason="the full SPE10 field is not available: set MESHLESS_SPE10_PATH to a directory with layers/layer_KK.csv.gz",
)


def test_shipped_layer_85():
    K = load_spe10_layer(85)
    assert K.shape == (60, 220, 3) and K.dtype == np.float64
    assert np.array_equal(K[..., 0], K[..., 1])
    assert 2.0e-3 < K[..., 0].min() < 2.5e-3 and K[..., 0].max() == pytest.approx(2.0e4)
    assert K[..., 0].mean() == pytest.approx(554.5, rel=1e-3)


def test_shipped_box_shape_and_slices():
    B = load_spe10_box(1, 60, 1, 60, 1, 60)
    assert B.shape == (60, 60, 60, 3)
    sub = load_spe10_box(3, 5, 10, 12, 7, 7)
    assert np.array_equal(sub, B[2:5, 9:12, 6:7])


def test_shipped_sha256():
    import hashlib

    import meshless_plugin.io.spe10 as s

    root = s._shipped_dir()
    digest, name = (root / "SHA256SUMS").read_text().split()
    assert hashlib.sha256((root / "layers" / name).read_bytes()).hexdigest() == digest


def test_missing_layer_names_layer_and_path(tmp_path, monkeypatch):
    monkeypatch.delenv("MESHLESS_SPE10_PATH", raising=False)
    with pytest.raises(FileNotFoundError, match="layer 12 not found"):
        load_spe10_layer(12)
    with pytest.raises(FileNotFoundError, match=str(tmp_path)):
        load_spe10_layer(85, path=tmp_path)
    with pytest.raises(ValueError, match="1..85"):
        load_spe10_layer(86)
    with pytest.raises(ValueError, match="J = 0..3"):
        load_spe10_box(1, 2, 0, 3, 1, 1)


@needs_full
def test_full_data_matches_shipped(monkeypatch):
    monkeypatch.setenv("MESHLESS_SPE10_PATH", str(FULL))
    assert np.array_equal(load_spe10_layer(85), load_spe10_layer(85, path=FULL))
    layer1 = load_spe10_layer(1)
    monkeypatch.delenv("MESHLESS_SPE10_PATH")
    shipped = load_spe10_box(1, 60, 1, 60, 1, 60)
    assert np.array_equal(layer1[:, :60], shipped[:, :, 0])
    full_box = load_spe10_box(1, 60, 1, 60, 58, 60, path=FULL)
    assert np.array_equal(full_box, shipped[:, :, 57:60])
    # row r = i + 60 j: check one raw value
    raw = np.loadtxt(FULL / "layers" / "layer_01.csv.gz", delimiter=",")
    assert np.array_equal(raw[7 + 60 * 11], layer1[7, 11])

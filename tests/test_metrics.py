"""Error metrics (wavetensor.relight._metrics)."""
from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("skimage")

from wavetensor.relight import _metrics as M  # noqa: E402


def test_relative_l2_and_psnr(rng):
    ref = rng.random((16, 20, 3))
    est = ref + 0.01 * rng.normal(size=ref.shape)
    assert np.isclose(M.relative_l2(est, ref), np.linalg.norm(est - ref) / np.linalg.norm(ref))
    mse = np.mean((est - ref) ** 2)
    assert np.isclose(M.psnr(est, ref), 10 * np.log10(ref.max() ** 2 / mse))
    assert M.psnr(ref, ref) is None and M.relative_l2(ref, ref) == 0.0
    mask = np.zeros((16, 20), bool)
    mask[4:8, 5:9] = True
    assert np.isclose(M.relative_l2(est, ref, mask),
                      np.linalg.norm((est - ref)[mask]) / np.linalg.norm(ref[mask]))


def test_ssim_and_dicts_are_json_ready(rng):
    ref = rng.random((12, 12, 3))
    assert np.isclose(M.ssim(ref, ref), 1.0)
    worse = M.ssim(ref + 0.3 * rng.random(ref.shape), ref)
    assert worse < M.ssim(ref + 0.03 * rng.random(ref.shape), ref) < 1.0
    d = M.image_metrics(ref * 1.01, ref)
    json.loads(json.dumps(d, allow_nan=False))
    assert set(d) >= {"relative_l2", "psnr", "ssim"}
    assert np.isclose(d["relative_l2"], 0.01)
    v = M.vertex_metrics(ref.reshape(-1, 3), ref.reshape(-1, 3))
    assert v["psnr"] is None and v["max_relative_error"] == 0.0
    json.loads(json.dumps(v, allow_nan=False))


def test_errors():
    with pytest.raises(ValueError, match="shape"):
        M.relative_l2(np.ones(3), np.ones(4))
    with pytest.raises(ValueError, match="finite"):
        M.relative_l2(np.array([np.nan]), np.ones(1))
    with pytest.raises(ValueError, match="data_range"):
        M.psnr(np.ones((4, 4)), np.zeros((4, 4)))
    with pytest.raises(ValueError, match="3x3"):
        M.ssim(np.ones((2, 5)), np.ones((2, 5)))


def test_ssim_over_the_object(rng):
    """Against a direct masked mean of skimage's SSIM map; the shared black background no
    longer lifts the score."""
    from skimage.metrics import structural_similarity
    ref = np.zeros((48, 48, 3))
    mask = np.zeros((48, 48), bool)
    mask[12:36, 10:40] = True
    ref[mask] = 0.2 + rng.random((mask.sum(), 3))
    est = ref.copy()
    est[mask] += 0.4 * rng.standard_normal((mask.sum(), 3))
    _, smap = structural_similarity(ref, est, data_range=float(ref.max()), win_size=7,
                                    channel_axis=-1, full=True)
    want = float(smap.mean(axis=-1)[mask].mean())
    assert M.ssim(est, ref, mask=mask) == pytest.approx(want, rel=1e-12)
    d = M.image_metrics(est, ref, mask=mask)
    assert d["ssim_over"] == "object" and d["ssim"] == pytest.approx(want, rel=1e-12)
    assert d["ssim"] < d["ssim_image"]
    assert M.image_metrics(est, ref)["ssim_over"] == "image"
    with pytest.raises(ValueError, match="selects no pixel"):
        M.ssim(est, ref, mask=np.zeros((48, 48), bool))

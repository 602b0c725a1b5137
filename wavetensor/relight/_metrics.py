"""Error metrics of relit results against the ground truth, as JSON-ready dicts.

* relative L2: ||est - ref||_2 / ||ref||_2 (over pixels or vertices, all channels);
* PSNR (dB) and SSIM through :mod:`skimage.metrics`, with ``data_range`` the reference's
  peak (``max(ref) - min(0, min(ref))``) unless given;
* with a mask (the object's pixels), every metric is taken over the object only: SSIM is
  the mean of skimage's local SSIM map (7 x 7 windows) over the masked pixels, so the
  black background, which both images share, does not inflate it; ``ssim_over`` in the
  dict says which region was used (``"object"`` or ``"image"``), and ``ssim_image`` gives
  the whole-image value beside it;

All values are plain Python floats.  A PSNR of an exact match (zero error) is infinite and is
reported as ``None`` (JSON ``null``) so that the dicts always serialise as strict JSON.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["relative_l2", "psnr", "ssim", "image_metrics", "vertex_metrics", "relative_error",
           "doubling_budgets"]


def _pair(est, ref):
    est = np.asarray(est, dtype=np.float64)
    ref = np.asarray(ref, dtype=np.float64)
    if est.shape != ref.shape:
        raise ValueError(f"estimate {est.shape} and reference {ref.shape} differ in shape")
    if not (np.all(np.isfinite(est)) and np.all(np.isfinite(ref))):
        raise ValueError("estimate and reference must be finite (no NaN or Inf)")
    return est, ref


def _masked(est, ref, mask):
    if mask is None:
        return est.ravel(), ref.ravel()
    mask = np.asarray(mask, dtype=bool)
    if mask.shape != est.shape[:mask.ndim]:
        raise ValueError(f"mask {mask.shape} does not match the image {est.shape}")
    return est[mask].ravel(), ref[mask].ravel()


def _data_range(ref, data_range):
    if data_range is None:
        data_range = float(ref.max() - min(0.0, ref.min())) if ref.size else 0.0
    data_range = float(data_range)
    if not data_range > 0:
        raise ValueError("data_range must be positive (the reference is all zero: give it)")
    return data_range


def relative_l2(est, ref, mask=None):
    """||est - ref|| / ||ref|| (inf when ref is zero and est is not, 0 when both are).

    Parameters
    ----------
    est, ref : array_like
        Estimate and reference, same shape.
    mask : array_like of bool, optional
        Elements (e.g. the object's pixels) over which to measure.

    Returns
    -------
    float
    """
    est, ref = _masked(*_pair(est, ref), mask)
    num, den = np.linalg.norm(est - ref), np.linalg.norm(ref)
    if den == 0:
        return 0.0 if num == 0 else math.inf
    return float(num / den)


def psnr(est, ref, data_range=None, mask=None):
    """Peak signal-to-noise ratio in dB (skimage), or None for an exact match."""
    from skimage.metrics import peak_signal_noise_ratio
    est, ref = _masked(*_pair(est, ref), mask)
    dr = _data_range(ref, data_range)
    if np.array_equal(est, ref):
        return None
    return float(peak_signal_noise_ratio(ref, est, data_range=dr))


def ssim(est, ref, data_range=None, mask=None):
    """Structural similarity (skimage) of two images (H, W) or (H, W, C).

    Parameters
    ----------
    est, ref : array_like
        Estimate and reference images.
    data_range : float, optional
        Peak value (default: the reference's peak).
    mask : (H, W) bool array, optional
        Average the local SSIM map over these pixels only (e.g. the object); default the
        whole image.

    Returns
    -------
    float
    """
    from skimage.metrics import structural_similarity
    est, ref = _pair(est, ref)
    if est.ndim not in (2, 3):
        raise ValueError(f"SSIM needs images (H, W) or (H, W, C), got shape {est.shape}")
    side = min(est.shape[:2])
    if side < 3:
        raise ValueError(f"SSIM needs images of at least 3x3 pixels, got {est.shape[:2]}")
    win = min(7, side if side % 2 else side - 1)
    kw = {"channel_axis": -1} if est.ndim == 3 else {}
    dr = _data_range(ref, data_range)
    if mask is None:
        return float(structural_similarity(ref, est, data_range=dr, win_size=win, **kw))
    mask = np.asarray(mask, dtype=bool)
    if mask.shape != est.shape[:2]:
        raise ValueError(f"mask {mask.shape} does not match the image {est.shape}")
    if not mask.any():
        raise ValueError("mask selects no pixel")
    _, smap = structural_similarity(ref, est, data_range=dr, win_size=win, full=True, **kw)
    if smap.ndim == 3:
        smap = smap.mean(axis=-1)
    return float(smap[mask].mean())


def image_metrics(est, ref, mask=None, data_range=None):
    """Relative L2, RMSE, max |error|, PSNR and SSIM, over ``mask`` if given.

    Parameters
    ----------
    est, ref : (H, W) or (H, W, C) arrays
        Rendered image and ground-truth image, linear values.
    mask : (H, W) bool array, optional
        Pixels covered by the object: every metric, SSIM included, is taken over these
        (SSIM: the local SSIM map averaged over them).
    data_range : float, optional
        Peak value for PSNR/SSIM (default: the reference's peak).

    Returns
    -------
    dict
        ``{"relative_l2", "rmse", "max_abs_error", "psnr", "ssim", "ssim_over",
        "ssim_image", "pixels", "data_range"}``; ``ssim_over`` is ``"object"`` (with a
        mask) or ``"image"``, ``ssim_image`` the whole-image SSIM.
    """
    est, ref = _pair(est, ref)
    dr = _data_range(ref, data_range)
    e, r = _masked(est, ref, mask)
    whole = ssim(est, ref, dr)
    return {
        "relative_l2": relative_l2(est, ref, mask),
        "rmse": float(np.sqrt(np.mean((e - r) ** 2))) if e.size else 0.0,
        "max_abs_error": float(np.max(np.abs(e - r))) if e.size else 0.0,
        "psnr": psnr(est, ref, dr, mask),
        "ssim": whole if mask is None else ssim(est, ref, dr, mask),
        "ssim_over": "image" if mask is None else "object",
        "ssim_image": whole,
        "pixels": int(est.shape[0] * est.shape[1] if mask is None else np.count_nonzero(mask)),
        "data_range": dr,
    }


def vertex_metrics(est, ref, data_range=None):
    """Metrics of per-vertex radiance (P, C) against the ground truth (P, C).

    Parameters
    ----------
    est, ref : array_like, shape (P, C)
        Relit and ground-truth radiance per vertex.
    data_range : float, optional
        Peak value for PSNR (default the reference's maximum).

    Returns
    -------
    dict
        ``{"relative_l2", "rmse", "max_abs_error", "max_relative_error", "psnr", "vertices"}``;
        ``max_relative_error`` is the largest per-vertex ||est_p - ref_p|| / ||ref_p|| over
        vertices whose reference is not zero.
    """
    est, ref = _pair(est, ref)
    dr = _data_range(ref, data_range)
    e2 = est.reshape(len(est), -1)
    r2 = ref.reshape(len(ref), -1)
    den = np.linalg.norm(r2, axis=1)
    num = np.linalg.norm(e2 - r2, axis=1)
    ok = den > 0
    return {
        "relative_l2": relative_l2(est, ref),
        "rmse": float(np.sqrt(np.mean((est - ref) ** 2))) if est.size else 0.0,
        "max_abs_error": float(np.max(np.abs(est - ref))) if est.size else 0.0,
        "max_relative_error": float(np.max(num[ok] / den[ok])) if np.any(ok) else 0.0,
        "psnr": psnr(est, ref, dr),
        "vertices": int(len(est)),
    }


def relative_error(B, ref):
    """||B - ref|| / ||ref||, with the denominator floored at 1e-300 (the model searches'
    error: a zero reference gives a huge error rather than inf or nan)."""
    return float(np.linalg.norm(B - ref) / max(np.linalg.norm(ref), 1e-300))


def doubling_budgets(N):
    """1, 2, 4, ... below N, then N: the budgets the model searches try."""
    out, b = [], 1
    while b < N:
        out.append(b)
        b *= 2
    return out + [N]

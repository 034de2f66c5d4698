"""The thesis's image pipeline (section 5.2.1, Fig. 5-9): pre-processing, segmentation, orientation.

* :func:`preprocess` -- CLAHE illumination correction, dull-razor hair removal
  (grey, black-hat, blur, threshold, inpaint; Fig. 5-11), median filter;
* :func:`segment` -- k-means (10 clusters, 100 iterations, epsilon 0.85) on the
  colours, then Otsu on the clustered image in grey; the lesion component (Fig. 5-12);
* :func:`orient` -- the lesion turned so its fitted ellipse's major axis is
  horizontal and its centroid (from the moments) is the centre of the frame (Fig. 5-13).

Images are OpenCV's BGR ``uint8`` arrays; masks are ``uint8`` 0 / 255.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ...errors import VpldError
from .config import MelanomaConfig

__all__ = ["Oriented", "lesion_component", "main_contour", "orient", "preprocess", "segment"]


def clahe(bgr: np.ndarray, clip: float, tiles: int) -> np.ndarray:
    """Contrast-limited adaptive histogram equalisation of the lightness only (Lab L channel)."""
    lab = cv2.cvtColor(bgr, cv2.COLOR_BGR2LAB)
    eq = cv2.createCLAHE(clipLimit=clip, tileGridSize=(tiles, tiles))
    lab[:, :, 0] = eq.apply(np.ascontiguousarray(lab[:, :, 0]))
    return cv2.cvtColor(lab, cv2.COLOR_LAB2BGR)


def dull_razor(bgr: np.ndarray, cfg: MelanomaConfig) -> tuple[np.ndarray, np.ndarray]:
    """Hair removal: (image with the hairs inpainted, hair mask)."""
    grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    k = cv2.getStructuringElement(cv2.MORPH_RECT, (cfg.blackhat_kernel, cfg.blackhat_kernel))
    hat = cv2.morphologyEx(grey, cv2.MORPH_BLACKHAT, k)
    hat = cv2.GaussianBlur(hat, (cfg.hair_blur, cfg.hair_blur), 0)
    _, hair = cv2.threshold(hat, cfg.hair_threshold, 255, cv2.THRESH_BINARY)
    return cv2.inpaint(bgr, hair, cfg.inpaint_radius, cv2.INPAINT_TELEA), hair


def preprocess(bgr: np.ndarray, cfg: MelanomaConfig) -> np.ndarray:
    """CLAHE -> dull razor -> median filter (the image the segmentation and the features see)."""
    img = clahe(bgr, cfg.clahe_clip, cfg.clahe_tiles)
    img, _ = dull_razor(img, cfg)
    return cv2.medianBlur(img, cfg.median_kernel)


def segment(bgr: np.ndarray, cfg: MelanomaConfig, seed: int = 0) -> np.ndarray:
    """k-means then Otsu: the lesion mask (0 / 255), possibly empty."""
    data = bgr.reshape(-1, 3).astype(np.float32)
    k = min(cfg.kmeans_clusters, data.shape[0])
    cv2.setRNGSeed(int(seed))
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, cfg.kmeans_iterations, cfg.kmeans_epsilon)
    _, labels, centers = cv2.kmeans(data, k, None, crit, cfg.kmeans_attempts, cv2.KMEANS_PP_CENTERS)
    clustered = np.clip(np.rint(centers), 0, 255).astype(np.uint8)[labels.ravel()].reshape(bgr.shape)
    grey = cv2.cvtColor(clustered, cv2.COLOR_BGR2GRAY)
    if grey.min() == grey.max():  # one colour: nothing to separate
        return np.zeros(grey.shape, np.uint8)
    # the lesion is darker than the skin around it
    _, dark = cv2.threshold(grey, 0, 255, cv2.THRESH_BINARY_INV + cv2.THRESH_OTSU)
    return lesion_component(dark, cfg.min_lesion_pixels)


def lesion_component(dark: np.ndarray, min_pixels: int) -> np.ndarray:
    """The largest component not touching the border (else the largest), holes filled."""
    n, lab, stats, _ = cv2.connectedComponentsWithStats((dark > 0).astype(np.uint8), connectivity=8)
    if n <= 1:
        return np.zeros(dark.shape, np.uint8)
    h, w = dark.shape
    x, y, bw, bh, area = (stats[1:, i] for i in range(5))
    inner = (x > 0) & (y > 0) & (x + bw < w) & (y + bh < h)
    pool = np.flatnonzero(inner) if inner.any() else np.arange(n - 1)
    best = int(pool[np.argmax(area[pool])]) + 1
    if stats[best, cv2.CC_STAT_AREA] < min_pixels:
        return np.zeros(dark.shape, np.uint8)
    comp = np.where(lab == best, 255, 0).astype(np.uint8)
    contours, _ = cv2.findContours(comp, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    filled = np.zeros_like(comp)
    cv2.drawContours(filled, contours, -1, 255, thickness=cv2.FILLED)
    return filled


def main_contour(mask: np.ndarray) -> np.ndarray:
    contours, _ = cv2.findContours((mask > 0).astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    return max(contours, key=cv2.contourArea)


@dataclass(frozen=True)
class Oriented:
    """The lesion turned and centred (odd square frame; the centroid is its centre pixel)."""

    mask: np.ndarray  # bool [n, n]
    grey: np.ndarray  # uint8 [n, n]
    major: float  # Q, full length of the fitted ellipse's major axis (px)
    minor: float  # q, full length of its minor axis (px)
    angle_deg: float  # the major axis's angle in the input image (turned by this)
    centroid: tuple[float, float]


def orient(mask: np.ndarray, grey: np.ndarray, *, source: str = "image") -> Oriented:
    """Fit the ellipse (orientation, Q, q) and the moments (centroid); turn and centre the lesion."""
    contour = main_contour(mask)
    if len(contour) < 5:
        raise VpldError("the lesion is too small to fit an ellipse", source=source, field="lesion",
                        value=len(contour), expected="a contour of at least 5 points")
    (_, _), (w, h), angle = cv2.fitEllipse(contour)
    # OpenCV gives the box's first side ``w`` at ``angle``; the major axis is the longer side
    major_angle = angle if w >= h else angle - 90.0
    m = cv2.moments((mask > 0).astype(np.uint8), binaryImage=True)
    cx, cy = m["m10"] / m["m00"], m["m01"] / m["m00"]
    ys, xs = np.nonzero(mask)
    reach = float(np.sqrt(((xs - cx) ** 2 + (ys - cy) ** 2).max()))
    n = 2 * int(np.ceil(reach)) + 5  # odd: the centre is a pixel, so flips map the centroid onto itself
    rot = cv2.getRotationMatrix2D((cx, cy), major_angle, 1.0)
    rot[0, 2] += (n - 1) / 2.0 - cx
    rot[1, 2] += (n - 1) / 2.0 - cy
    m_rot = cv2.warpAffine((mask > 0).astype(np.uint8), rot, (n, n), flags=cv2.INTER_NEAREST, borderValue=0)
    g_rot = cv2.warpAffine(grey, rot, (n, n), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return Oriented(m_rot > 0, g_rot, float(max(w, h)), float(min(w, h)), float(major_angle), (cx, cy))

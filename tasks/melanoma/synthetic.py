"""SYNTHETIC dermoscopy-like lesion images, for tests and the demo (PH2 cannot be downloaded here).

These are drawings, not lesions: a pinkish skin with low-frequency shading,
a dermoscope vignette and a few dark hairs, and a pigmented blob whose border
irregularity, asymmetry, size, colour variety and edge blur grow from common
nevus to atypical nevus to melanoma (the ABCD cues of section 5.2.1). They let
the whole pipeline run; no accuracy measured on them says anything about skin.

Every file, folder and record made here is named ``syntheticNNN`` and every
folder gets a ``SYNTHETIC.txt`` note, so they cannot pass for PH2.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from .ph2 import DIAGNOSES, IMAGES_DIR, TABLE_NAME

__all__ = ["SIZE", "class_mix", "synthetic_cases", "synthetic_lesion", "write_synthetic_ph2"]

SIZE = (280, 384)  # rows, columns: half of PH2's 560 x 768, keeps the demo fast

# Each image draws a latent "atypia" m in [0, 1] from a range that depends on its
# diagnosis; the ranges overlap (as atypical nevi resemble melanomas), so the
# classes are not separable and a classifier has something to learn.
_ATYPIA = {0: (0.0, 0.55), 1: (0.2, 0.8), 2: (0.45, 1.0)}
# secondary colours (RGB) and the atypia from which each may appear
_COLOURS = [((95, 60, 35), 0.0), ((80, 50, 30), 0.25), ((35, 25, 25), 0.5), ((95, 95, 130), 0.6),
            ((140, 40, 40), 0.75), ((200, 200, 205), 0.85)]


def _style(rng: np.random.Generator, diagnosis: int) -> dict:
    m = rng.uniform(*_ATYPIA[int(diagnosis)])
    base = (120 - 45 * m, 75 - 30 * m, 45 - 15 * m)
    others = [(c, 0.9 - 0.4 * m) for c, start in _COLOURS if m >= start and rng.random() < 0.8]
    return {"radius": (0.15 + 0.12 * m, 0.2 + 0.12 * m), "wobble": 0.02 + 0.12 * m,
            "stretch": (0.0, 0.1 + 0.35 * m), "blur": 2 + 3 * m, "colours": [base, *others]}


def class_mix(n: int) -> list[int]:
    """PH2's class proportions (80 / 80 / 40 of 200) for ``n`` images: diagnoses in order."""
    mel = max(1, round(n * 0.2))
    atyp = (n - mel) // 2
    return [0] * (n - mel - atyp) + [1] * atyp + [2] * mel


def _smooth_noise(rng: np.random.Generator, shape: tuple[int, int], scale: float) -> np.ndarray:
    small = rng.standard_normal((max(2, int(shape[0] / scale)), max(2, int(shape[1] / scale))))
    return cv2.resize(small, (shape[1], shape[0]), interpolation=cv2.INTER_CUBIC)


def synthetic_lesion(rng: np.random.Generator, diagnosis: int,
                     size: tuple[int, int] = SIZE) -> tuple[np.ndarray, np.ndarray]:
    """One SYNTHETIC image (BGR uint8) and its lesion mask (0 / 255)."""
    h, w = size
    st = _style(rng, diagnosis)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    # skin: pinkish beige with shading, darker towards the corners (dermoscope vignette)
    skin = np.array([230.0, 186.0, 170.0]) + rng.uniform(-10, 10, 3)
    shade = 4.0 * _smooth_noise(rng, size, 40.0)
    r_c = np.hypot((yy - h / 2) / (h / 2), (xx - w / 2) / (w / 2))
    vignette = np.clip(r_c - 1.15, 0, None) * 160.0
    rgb = skin[None, None, :] + shade[..., None] - vignette[..., None]
    # lesion: a blob whose radius wobbles with a few border harmonics
    cy, cx = h / 2 + rng.uniform(-0.08, 0.08) * h, w / 2 + rng.uniform(-0.08, 0.08) * w
    r0 = rng.uniform(*st["radius"]) * min(h, w)
    stretch = rng.uniform(*st["stretch"])
    tilt = rng.uniform(0, np.pi)
    dy, dx = yy - cy, xx - cx
    u = (dx * np.cos(tilt) + dy * np.sin(tilt)) / (1.0 + stretch)
    v = -dx * np.sin(tilt) + dy * np.cos(tilt)
    theta, rad = np.arctan2(v, u), np.hypot(u, v)
    wob = np.zeros_like(theta)
    for k in range(2, 9):
        wob += rng.uniform(0, st["wobble"]) / (k / 2) * np.cos(k * theta + rng.uniform(0, 2 * np.pi))
    inside = rad <= r0 * (1.0 + wob)
    mask = inside.astype(np.uint8) * 255
    alpha = cv2.GaussianBlur(inside.astype(np.float64), (0, 0), st["blur"])
    # paint: the first colour everywhere, the others in smooth random regions
    first, *others = st["colours"]
    paint = np.broadcast_to(np.asarray(first, dtype=np.float64), (h, w, 3)).copy()
    for c, rarity in others:
        region = _smooth_noise(rng, size, r0 / 2.5) > rarity + rng.uniform(-0.2, 0.2)
        paint[region] = c
    paint += 6.0 * rng.standard_normal((h, w, 1))  # fine texture
    rgb = rgb * (1 - alpha[..., None]) + paint * alpha[..., None]
    img = np.ascontiguousarray(np.clip(rgb, 0, 255).astype(np.uint8)[:, :, ::-1])
    # hairs: thin dark curves across the image (what the dull razor removes)
    for _ in range(int(rng.integers(0, 5))):
        t = np.linspace(0.0, 1.0, 40)[:, None]
        p0, p1, p2 = (rng.uniform(0, 1, 2) * [w, h] for _ in range(3))
        pts = (1 - t) ** 2 * p0 + 2 * t * (1 - t) * p1 + t**2 * p2  # a smooth quadratic curve
        cv2.polylines(img, [np.rint(pts).astype(np.int32)], False, (35, 30, 30), thickness=int(rng.integers(1, 3)),
                      lineType=cv2.LINE_AA)
    return img, mask


def write_synthetic_ph2(root: str | Path, n: int, seed: int, size: tuple[int, int] = SIZE) -> Path:
    """Write ``n`` SYNTHETIC images in PH2's layout (table, images, masks) under ``root``."""
    base = Path(root)
    images = base / IMAGES_DIR
    images.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    header = ("||   Name || Histological Diagnosis || Clinical Diagnosis || Asymmetry | Pigment Network | "
              "Dots/Globules | Streaks | Regression Areas | Blue-Whitish Veil ||           Colors ||")
    lines = [header]
    for i, diag in enumerate(class_mix(n), 1):
        name = f"synthetic{i:03d}"
        img, mask = synthetic_lesion(rng, diag, size)
        d = images / name
        (d / f"{name}_Dermoscopic_Image").mkdir(parents=True, exist_ok=True)
        (d / f"{name}_lesion").mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(d / f"{name}_Dermoscopic_Image" / f"{name}.bmp"), img)
        cv2.imwrite(str(d / f"{name}_lesion" / f"{name}_lesion.bmp"), mask)
        lines.append(f"|| {name} ||  || {diag} || 0 | T | A | A | A | A || 3 ||")
    (base / TABLE_NAME).write_text("\n".join(lines) + "\n", encoding="utf-8")
    (base / "SYNTHETIC.txt").write_text(
        f"SYNTHETIC lesion images made by vpld-hw (seed {seed}, {n} images: "
        + ", ".join(f"{class_mix(n).count(k)} {d}" for k, d in enumerate(DIAGNOSES))
        + "). Drawings for tests and demos, not skin lesions; not PH2.\n", encoding="utf-8")
    return base


def synthetic_cases(n: int, seed: int, size: tuple[int, int] = SIZE) -> tuple[list, dict]:
    """``n`` SYNTHETIC cases in memory: (cases, name -> (image, mask)) for build_features."""
    from .ph2 import Case

    rng = np.random.default_rng(seed)
    cases, images = [], {}
    for i, diag in enumerate(class_mix(n), 1):
        name = f"synthetic{i:03d}"
        images[name] = synthetic_lesion(rng, diag, size)
        cases.append(Case(name, Path(f"<synthetic seed {seed}>/{name}.bmp"), None, diag))
    return cases, images

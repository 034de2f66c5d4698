"""Features of a whole data set: extraction with augmentation, the ``features.npz`` file, the split.

:func:`build_features` runs the pipeline over PH2 cases (or synthetic ones),
then balances the classes as the thesis does: the melanoma images are copied
with random transformations (rotation, flip, scale) and extracted again until
there are as many as benign images (PH2: 40 -> 160 beside 80 + 80). An image
that cannot be read, has a mask of the wrong size, or whose lesion comes out
empty is skipped with a warning naming the file -- never a NaN feature.

:func:`split` is the stratified 75 / 25 split, seeded, with every augmented
copy on the side of its source image; :func:`normalise` maps each feature to
[0, 1] with the training set's minimum and maximum.
"""

from __future__ import annotations

import io
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from ...cache import write_atomic
from ...errors import VpldError
from ...interrupt import hook
from .config import MelanomaConfig
from .features import FEATURE_NAMES, extract
from .ph2 import Case, read_image, read_mask

__all__ = [
    "FEATURES_FORMAT",
    "Dataset",
    "FeatureSet",
    "augment",
    "build_features",
    "load_features",
    "make_dataset",
    "normalise",
    "save_features",
    "split",
]

FEATURES_FORMAT = "vpld-hw.melanoma-features/1"
_AUG = "~aug"


def augment(bgr: np.ndarray, mask: np.ndarray | None, rng: np.random.Generator,
            scale_range: tuple[float, float]) -> tuple[np.ndarray, np.ndarray | None]:
    """A random rotation (any angle), flip (probability 1/2) and scale of an image and its mask."""
    h, w = bgr.shape[:2]
    angle = rng.uniform(0.0, 360.0)
    scale = rng.uniform(*scale_range)
    flip = rng.random() < 0.5
    rot = cv2.getRotationMatrix2D(((w - 1) / 2.0, (h - 1) / 2.0), angle, scale)
    img = cv2.warpAffine(bgr, rot, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT_101)
    m = None if mask is None else cv2.warpAffine(mask, rot, (w, h), flags=cv2.INTER_NEAREST, borderValue=0)
    if flip:
        img = np.ascontiguousarray(img[:, ::-1])
        m = None if m is None else np.ascontiguousarray(m[:, ::-1])
    return img, m


@dataclass
class FeatureSet:
    """Raw (unnormalised) features of every extracted image, original and augmented."""

    features: np.ndarray  # [N, 16] float64
    diagnosis: np.ndarray  # [N] int: 0 common nevus, 1 atypical nevus, 2 melanoma
    names: np.ndarray  # [N] str: "IMD058", "IMD058~aug1", ...
    sources: np.ndarray  # [N] str: the original image of each row
    dice: np.ndarray  # [N] float: segmentation vs the expert mask, -1 when there is none
    extractor_version: str
    synthetic: bool
    masks: str = "segment"
    skipped: list = field(default_factory=list)  # [(file, reason)]
    meta: dict = field(default_factory=dict)

    @property
    def labels(self) -> np.ndarray:
        """1 malignant (melanoma), 0 benign (common or atypical nevus)."""
        return (self.diagnosis == 2).astype(np.int8)

    def __len__(self) -> int:
        return int(self.features.shape[0])


def _image_seed(seed: int, name: str) -> int:
    return int(np.random.SeedSequence([seed, *name.encode()]).generate_state(1)[0] & 0x7FFFFFFF)  # a C int (OpenCV)


def build_features(cases: list[Case], cfg: MelanomaConfig, *, seed: int = 0, masks: str = "segment",
                   progress: Callable[[int, int, str], None] | None = None,
                   warn: Callable[[str], None] | None = None,
                   images: dict | None = None) -> FeatureSet:
    """Extract the features of ``cases`` and augment the melanomas to the benign count.

    ``masks="segment"`` segments every image (the thesis); ``"ph2"`` uses the
    expert lesion masks instead. ``images`` may hold already-loaded
    ``name -> (bgr, mask)`` (the in-memory synthetic set).
    """
    if masks not in ("segment", "ph2"):
        raise VpldError(field="--masks", value=masks, expected="'segment' or 'ph2'")
    say = warn or (lambda msg: None)
    rows: list[tuple[str, str, int, np.ndarray, float]] = []
    skipped: list[tuple[str, str]] = []
    loaded: dict[str, tuple[np.ndarray, np.ndarray | None, Case]] = {}
    n_mel = sum(c.malignant for c in cases)
    n_ben = len(cases) - n_mel
    extra = max(0, n_ben - n_mel) if n_mel else 0
    total = len(cases) + extra
    done = 0

    def one(name: str, source: str, case: Case, bgr: np.ndarray, gt: np.ndarray | None) -> None:
        nonlocal done
        try:
            if masks == "ph2" and gt is None:
                raise VpldError("no expert lesion mask for --masks ph2", source=str(case.image), field="mask",
                                expected=f"{case.name}_lesion/{case.name}_lesion.bmp")
            f, seg = extract(bgr, cfg, seed=_image_seed(seed, name), source=f"{case.image} ({name})",
                             mask=gt if masks == "ph2" else None)
            dice = -1.0
            if gt is not None:
                a, b = seg > 0, gt > 0
                dice = float(2.0 * (a & b).sum() / max(1, a.sum() + b.sum()))
            rows.append((name, source, case.diagnosis, f, dice))
        except VpldError as err:
            skipped.append((str(case.image), str(err)))
            say(f"skipped {name}: {err}")
        done += 1
        hook("features.image", done=done, name=name)  # test-only (vpld_hw.interrupt)
        if progress is not None:
            progress(done, total, name)

    for case in cases:
        try:
            if images is not None and case.name in images:
                bgr, gt = images[case.name]
            else:
                bgr = read_image(case.image)
                gt = read_mask(case.mask, bgr.shape[:2]) if case.mask is not None else None
        except VpldError as err:
            skipped.append((str(getattr(err, "source", case.image)), str(err)))
            say(f"skipped {case.name}: {err}")
            done += 1
            if progress is not None:
                progress(done, total, case.name)
            continue
        loaded[case.name] = (bgr, gt, case)
        one(case.name, case.name, case, bgr, gt)
    # balance: augmented copies of the melanomas that were extracted, round robin in a seeded order
    mels = [r[0] for r in rows if r[2] == 2]
    if extra and mels:
        order = [mels[i] for i in np.random.default_rng(seed).permutation(len(mels))]
        count: dict[str, int] = {}
        for k in range(extra):
            src = order[k % len(order)]
            count[src] = count.get(src, 0) + 1
            name = f"{src}{_AUG}{count[src]}"
            bgr, gt, case = loaded[src]
            img, m = augment(bgr, gt, np.random.default_rng(_image_seed(seed + 1, name)), cfg.scale_range)
            one(name, src, case, img, m)
    if not rows:
        raise VpldError("no image could be used", field="--data", value=f"{len(cases)} images",
                        expected="readable images with a lesion")
    return FeatureSet(
        features=np.stack([r[3] for r in rows]),
        diagnosis=np.array([r[2] for r in rows], dtype=np.int8),
        names=np.array([r[0] for r in rows]),
        sources=np.array([r[1] for r in rows]),
        dice=np.array([r[4] for r in rows]),
        extractor_version=cfg.extractor_version,
        synthetic=any(c.synthetic for c in cases),
        masks=masks,
        skipped=skipped,
        meta={"seed": int(seed), "images": len(cases), "augmented": int(sum(_AUG in r[0] for r in rows))},
    )


def save_features(path: str | Path, fs: FeatureSet) -> None:
    """Write ``features.npz`` atomically (no pickles: strings as unicode arrays, metadata as JSON)."""
    meta = {"format": FEATURES_FORMAT, "extractor_version": fs.extractor_version, "synthetic": fs.synthetic,
            "masks": fs.masks, "feature_names": list(FEATURE_NAMES), "skipped": fs.skipped,
            "opencv": cv2.__version__, **fs.meta}
    try:
        import skimage

        meta["scikit-image"] = skimage.__version__
    except ImportError:  # pragma: no cover
        pass
    buf = io.BytesIO()
    np.savez_compressed(buf, features=fs.features, diagnosis=fs.diagnosis, names=fs.names, sources=fs.sources,
                        dice=fs.dice, meta=np.array(json.dumps(meta)))
    write_atomic(Path(path), buf.getvalue())


def load_features(path: str | Path, cfg: MelanomaConfig, *, option: str = "--features") -> FeatureSet:
    """Read a ``features.npz``; a file from another extractor version or a damaged one is refused."""
    src = str(path)
    if not Path(path).is_file():
        raise VpldError("no such file", source=src, field=option)
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
        meta = json.loads(str(data["meta"]))
    except (OSError, ValueError, KeyError, EOFError) as err:
        raise VpldError(f"not a features file ({type(err).__name__}: {err})", source=src, field=option,
                        expected="a features.npz from `vpld-hw features melanoma`") from None
    if not isinstance(meta, dict) or meta.get("format") != FEATURES_FORMAT:
        raise VpldError("not a melanoma features file", source=src, field="format",
                        value=meta.get("format") if isinstance(meta, dict) else None, expected=repr(FEATURES_FORMAT))
    if meta.get("extractor_version") != cfg.extractor_version:
        raise VpldError("made by another feature extractor version (extract the features again)", source=src,
                        field="extractor_version", value=meta.get("extractor_version"),
                        expected=repr(cfg.extractor_version))
    try:
        f = np.asarray(data["features"], dtype=np.float64)
        n = f.shape[0]
        ok = f.ndim == 2 and f.shape[1] == len(FEATURE_NAMES)
        ok = ok and all(np.asarray(data[k]).shape == (n,) for k in ("diagnosis", "names", "sources", "dice"))
    except KeyError as err:
        raise VpldError(f"damaged features file: missing {err}", source=src) from None
    if not ok:
        raise VpldError("damaged features file", source=src, field="features.shape", value=tuple(f.shape),
                        expected=f"[N, {len(FEATURE_NAMES)}] with N names, diagnoses, sources")
    if not np.isfinite(f).all():
        i, j = (int(v) for v in np.argwhere(~np.isfinite(f))[0])
        raise VpldError("damaged features file", source=src, field=f"{data['names'][i]}.{FEATURE_NAMES[j]}",
                        value=float(f[i, j]), expected="a finite number")
    diag = np.asarray(data["diagnosis"]).astype(np.int8)
    if not np.isin(diag, (0, 1, 2)).all():
        raise VpldError("damaged features file", source=src, field="diagnosis", expected="0, 1 or 2")
    return FeatureSet(f, diag, np.asarray(data["names"]).astype(str), np.asarray(data["sources"]).astype(str),
                      np.asarray(data["dice"], dtype=np.float64), meta["extractor_version"],
                      bool(meta.get("synthetic")),
                      str(meta.get("masks", "segment")), [tuple(s) for s in meta.get("skipped", [])],
                      {k: meta[k] for k in ("seed", "images", "augmented") if k in meta})


def split(fs: FeatureSet, seed: int, train_fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """Stratified by class, grouped by source image, seeded: (train rows, test rows)."""
    rng = np.random.default_rng(seed)
    train: list[int] = []
    labels = fs.labels
    for cls in (0, 1):
        srcs = sorted(set(fs.sources[labels == cls].tolist()))
        if not srcs:
            raise VpldError("one class is missing", source="features", field="labels", value=f"no class {cls}",
                            expected="benign and malignant images")
        perm = [srcs[i] for i in rng.permutation(len(srcs))]
        k = round(train_fraction * len(perm))
        k = min(max(k, 1), len(perm) - 1) if len(perm) > 1 else len(perm)
        chosen = set(perm[:k])
        train += [i for i in np.flatnonzero(labels == cls) if fs.sources[i] in chosen]
    tr = np.array(sorted(train), dtype=np.int64)
    te = np.setdiff1d(np.arange(len(fs)), tr)
    return tr, te


def normalise(x_train: np.ndarray, x_test: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Min-max to [0, 1] with the training set's range (a constant feature becomes 0); test clipped."""
    lo, hi = x_train.min(axis=0), x_train.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)

    def apply(x: np.ndarray) -> np.ndarray:
        return np.clip(np.where(hi > lo, (x - lo) / span, 0.0), 0.0, 1.0)

    return apply(x_train), apply(x_test), lo, hi


@dataclass
class Dataset:
    """Normalised training and test vectors with labels (1 malignant)."""

    x_train: np.ndarray
    y_train: np.ndarray
    x_test: np.ndarray
    y_test: np.ndarray
    names_train: np.ndarray
    names_test: np.ndarray
    synthetic: bool
    meta: dict


def make_dataset(fs: FeatureSet, cfg: MelanomaConfig, split_seed: int) -> Dataset:
    tr, te = split(fs, split_seed, cfg.train_fraction)
    if te.size == 0:
        raise VpldError("too few images for a test set", source="features", field="images", value=len(fs),
                        expected="at least two source images per class")
    xtr, xte, lo, hi = normalise(fs.features[tr], fs.features[te])
    y = fs.labels
    meta = {"split_seed": int(split_seed), "train": int(tr.size), "test": int(te.size),
            "train_malignant": int(y[tr].sum()), "test_malignant": int(y[te].sum()),
            "extractor_version": fs.extractor_version, "masks": fs.masks, "synthetic": fs.synthetic,
            "normalise": {"min": lo.tolist(), "max": hi.tolist()}}
    return Dataset(np.ascontiguousarray(xtr), y[tr].astype(np.int8), np.ascontiguousarray(xte), y[te].astype(np.int8),
                   fs.names[tr], fs.names[te], fs.synthetic, meta)

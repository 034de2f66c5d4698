"""Reading the PH2 data set as distributed (Mendonca et al., 2013; thesis section 5.2.1).

Layout (``PATH`` is the folder that holds the table)::

    PATH/PH2_dataset.txt
    PATH/PH2 Dataset images/IMD003/IMD003_Dermoscopic_Image/IMD003.bmp
    PATH/PH2 Dataset images/IMD003/IMD003_lesion/IMD003_lesion.bmp     (expert lesion mask)

(the images folder may also be ``PATH`` itself). The table is PH2's text form:
rows ``|| IMD003 || <histology> || 0 || ... ||`` under a header naming the
columns; the "Clinical Diagnosis" column holds 0 common nevus, 1 atypical
nevus, 2 melanoma. Folders named ``syntheticNNN`` are images made by
:mod:`.synthetic`, never real lesions; every record keeps that mark.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ...errors import VpldError

__all__ = ["DIAGNOSES", "IMAGES_DIR", "TABLE_NAME", "Case", "load_ph2", "parse_table", "read_image", "read_mask"]

DIAGNOSES = ("common nevus", "atypical nevus", "melanoma")
MELANOMA = 2
TABLE_NAME = "PH2_dataset.txt"
IMAGES_DIR = "PH2 Dataset images"
_NAME = re.compile(r"^(IMD\d+|synthetic\d+)$")


@dataclass(frozen=True)
class Case:
    name: str
    image: Path
    mask: Path | None
    diagnosis: int  # index into DIAGNOSES

    @property
    def malignant(self) -> bool:
        return self.diagnosis == MELANOMA

    @property
    def synthetic(self) -> bool:
        return self.name.startswith("synthetic")


def parse_table(path: Path) -> list[tuple[str, int]]:
    """(name, clinical diagnosis) per row of a PH2 text table."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as err:
        raise VpldError(f"cannot read the PH2 table: {err}", source=str(path)) from None
    col = None
    rows: list[tuple[str, int]] = []
    for lineno, line in enumerate(text.splitlines(), 1):
        if not line.lstrip().startswith("||"):
            continue  # PH2's legend lines under the table
        cells = [c.strip() for c in line.strip().split("||")]
        if col is None:
            lowered = [c.lower() for c in cells]
            if "clinical diagnosis" in lowered and "name" in lowered:
                col = (lowered.index("name"), lowered.index("clinical diagnosis"))
            continue
        name, diag = cells[col[0]] if col[0] < len(cells) else "", cells[col[1]] if col[1] < len(cells) else ""
        if not _NAME.match(name):
            continue
        if diag not in ("0", "1", "2"):
            raise VpldError(source=f"{path}:{lineno}", field=f"{name}: Clinical Diagnosis", value=diag,
                            expected="0 (common nevus), 1 (atypical nevus) or 2 (melanoma)")
        rows.append((name, int(diag)))
    if col is None:
        raise VpldError("not a PH2 table", source=str(path), field="header",
                        expected="a '|| Name || ... || Clinical Diagnosis || ...' header line")
    if not rows:
        raise VpldError("the PH2 table lists no images", source=str(path), field="rows",
                        expected="rows like '|| IMD003 || || 0 || ...'")
    return rows


def load_ph2(root: str | Path, warn=None) -> list[Case]:
    """The cases of a PH2 folder; images listed in the table but missing are skipped with a warning."""
    base = Path(root)
    if not base.is_dir():
        raise VpldError("not a directory", field="--data", value=str(root), expected="a PH2 folder")
    table = base / TABLE_NAME
    if not table.is_file():
        xlsx = (base / "PH2_dataset.xlsx").exists()
        hint = " (only PH2_dataset.xlsx found: save it as text, PH2's .txt form)" if xlsx else ""
        raise VpldError(f"does not look like PH2: no {TABLE_NAME}{hint}", field="--data", value=str(root),
                        expected=f"a folder with {TABLE_NAME} and "
                                 f"'{IMAGES_DIR}/IMDxxx/IMDxxx_Dermoscopic_Image/IMDxxx.bmp'")
    images = base / IMAGES_DIR if (base / IMAGES_DIR).is_dir() else base
    cases = []
    for name, diag in parse_table(table):
        folder = images / name
        img = folder / f"{name}_Dermoscopic_Image" / f"{name}.bmp"
        if not img.is_file():
            if warn is not None:
                warn(f"{img}: listed in {TABLE_NAME} but missing; skipped")
            continue
        mask = folder / f"{name}_lesion" / f"{name}_lesion.bmp"
        cases.append(Case(name, img, mask if mask.is_file() else None, diag))
    if not cases:
        raise VpldError("does not look like PH2: none of the table's images is there", field="--data", value=str(root),
                        expected=f"'{IMAGES_DIR}/IMDxxx/IMDxxx_Dermoscopic_Image/IMDxxx.bmp' for the table's rows")
    return cases


def read_image(path: Path) -> np.ndarray:
    """A colour image as BGR uint8 (VpldError naming the file if it is not one)."""
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None or img.size == 0:
        raise VpldError("not an image OpenCV can read", source=str(path), field="image",
                        expected="a BMP/PNG/JPEG image")
    return img


def read_mask(path: Path, shape: tuple[int, int]) -> np.ndarray:
    """A lesion mask (0 / 255) that must be the image's size."""
    m = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if m is None or m.size == 0:
        raise VpldError("not an image OpenCV can read", source=str(path), field="mask", expected="a BMP/PNG mask")
    if m.shape != tuple(shape):
        raise VpldError("mask of the wrong size", source=str(path), field="mask.shape",
                        value=f"{m.shape[1]}x{m.shape[0]}",
                        expected=f"{shape[1]}x{shape[0]} like its image")
    return np.where(m > 127, 255, 0).astype(np.uint8)

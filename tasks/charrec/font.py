"""The 7x5 letters A-Z (``font.toml``) and their noisy copies.

``letters(cfg)`` -> ``[26, 7, 5]`` uint8 images, ``inputs(cfg)`` -> ``[26, 35]``
(flattened row by row, thesis Fig. 5-2; sample i is letter i, so the labels
are ``0..25``). ``noisy(x, labels, flips, trials, rng)`` flips ``flips``
distinct pixels in each of ``trials`` copies of every letter.
"""

from __future__ import annotations

import string
import tomllib
from pathlib import Path

import numpy as np

from ...errors import VpldError
from .config import CharrecConfig

__all__ = ["COLUMNS", "LETTERS", "PIXELS", "ROWS", "inputs", "letters", "load_font", "noisy"]

LETTERS = string.ascii_uppercase
ROWS, COLUMNS = 7, 5
PIXELS = ROWS * COLUMNS


def load_font(path: str | Path) -> np.ndarray:
    """``font.toml`` -> ``[26, 7, 5]`` uint8 (1 = lit dot), every letter checked."""
    src = str(path)
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise VpldError("no such file", source=src) from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise VpldError(f"cannot read font: {err}", source=src) from None
    font, table = data.get("font", {}), data.get("letters")
    lit, unlit = font.get("lit", "#"), font.get("unlit", ".")
    if (font.get("rows"), font.get("columns")) != (ROWS, COLUMNS):
        raise VpldError(source=src, field="font.rows/columns", value=(font.get("rows"), font.get("columns")),
                        expected=f"({ROWS}, {COLUMNS})")
    if not isinstance(table, dict) or sorted(table) != list(LETTERS):
        got = sorted(table) if isinstance(table, dict) else type(table).__name__
        raise VpldError(source=src, field="letters", value=got, expected="exactly the letters A-Z")
    out = np.zeros((len(LETTERS), ROWS, COLUMNS), dtype=np.uint8)
    for i, ch in enumerate(LETTERS):
        rows = table[ch]
        if not isinstance(rows, list) or len(rows) != ROWS or not all(isinstance(r, str) and len(r) == COLUMNS for r in rows):
            raise VpldError(source=src, field=f"letters.{ch}", value=rows, expected=f"{ROWS} strings of {COLUMNS} dots")
        for r, line in enumerate(rows):
            for c, dot in enumerate(line):
                if dot not in (lit, unlit):
                    raise VpldError(source=src, field=f"letters.{ch}[{r}]", value=line, expected=f"only {lit!r} and {unlit!r}")
                out[i, r, c] = dot == lit
    flat = out.reshape(len(LETTERS), -1)
    if np.unique(flat, axis=0).shape[0] != len(LETTERS):
        raise VpldError("two letters are drawn alike", source=src, field="letters", expected="26 distinct images")
    return out


def letters(cfg: CharrecConfig) -> np.ndarray:
    """The configured letters ``[26, 7, 5]`` as input values (a lit dot is ``cfg.lit_value``)."""
    img = load_font(cfg.font)
    return img if cfg.lit_value == 1 else (1 - img).astype(np.uint8)


def inputs(cfg: CharrecConfig) -> np.ndarray:
    """``[26, 35]`` uint8: letter i flattened row by row (thesis Fig. 5-2)."""
    return np.ascontiguousarray(letters(cfg).reshape(len(LETTERS), PIXELS))


def noisy(x: np.ndarray, flips: int, trials: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``trials`` copies of each row of ``x`` [n, 35] with ``flips`` distinct pixels inverted.

    Returns (samples [n * trials, 35] uint8, labels [n * trials]); copy t of row
    i is sample ``t * n + i``. The pixels are the first ``flips`` of a random
    permutation per copy (one ``rng.random`` draw of [n * trials, 35]).
    """
    n, m = x.shape
    if not 0 <= flips <= m:
        raise VpldError(field="flips", value=flips, expected=f"0 .. {m}")
    base = np.tile(np.asarray(x, dtype=np.uint8), (trials, 1))
    pick = np.argsort(rng.random(base.shape), axis=1, kind="stable")[:, :flips]
    rows = np.repeat(np.arange(base.shape[0]), flips)
    base[rows, pick.ravel()] ^= 1
    return base, np.tile(np.arange(n), trials)

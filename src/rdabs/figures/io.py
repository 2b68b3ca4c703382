"""Writing figures: ``save_figure(fig, path_without_suffix)`` -> ``.pdf`` and ``.png``, atomically.

Fonts are embedded as TrueType (``pdf.fonttype = 42``). Determinism: the PDF is written with ``metadata={"CreationDate": None}`` (no timestamp; the
remaining Producer string only names the matplotlib version) and the PNG with
``metadata={"Software": None}``; font subsetting and the Agg rasteriser are deterministic, so the same
figure built twice gives byte-identical files with the same matplotlib version (checked in
tests/figures/test_io.py).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

from rdabs.outputs import atomic_open

__all__ = ["save_figure", "PNG_DPI"]

PNG_DPI = 200

#: TrueType (Type 42) font embedding in the PDF: selectable text, what journals ask for.
_RC = {"pdf.fonttype": 42}

_METADATA = {"pdf": {"CreationDate": None, "ModDate": None}, "png": {"Software": None}}


def _atomic_savefig(fig, target: Path, fmt: str, **kw) -> None:
    with atomic_open(target) as fh, matplotlib.rc_context(_RC):
        fig.savefig(fh, format=fmt, metadata=_METADATA[fmt], **kw)


def save_figure(fig, path_without_suffix, *, dpi: int = PNG_DPI, formats=("pdf", "png")) -> list:
    """Write ``fig`` to ``<path>.pdf`` and ``<path>.png`` (``dpi`` for the PNG), each via a temporary file
    in the same directory and ``os.replace`` (:func:`rdabs.outputs.atomic_open`), so a reader never
    sees a partial file.

    ``path_without_suffix`` may not end in ``.pdf``/``.png`` (give the stem). Returns the written paths.
    """
    stem = Path(path_without_suffix)
    if stem.suffix.lower() in (".pdf", ".png"):
        raise ValueError(f"path_without_suffix must not have a suffix, got {str(path_without_suffix)!r}")
    bad = [f for f in formats if f not in _METADATA]
    if bad:
        raise ValueError(f"formats must be among {sorted(_METADATA)}, got {list(formats)}")
    out = []
    for fmt in formats:
        target = stem.with_name(stem.name + "." + fmt)
        kw = {"dpi": dpi} if fmt == "png" else {}
        _atomic_savefig(fig, target, fmt, **kw)
        out.append(target)
    return out

"""Where the real recordings of `../shared/data/real/` are, for tests that skip without them.

A fresh clone of the project alone has no `../shared`; the folder is looked for beside the
checkout and beside its parent folder (a worktree of the checkout)."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def real_data(*parts: str) -> Path:
    """`shared/data/real/<parts>` of the first folder above the checkout that has it; skips the
    test with the reason when none has."""
    for folder in ROOT.parents:
        path = folder.joinpath("shared", "data", "real", *parts)
        if path.exists():
            return path
    pytest.skip(f"no shared/data/real/{'/'.join(parts)} beside the checkout ({ROOT})")

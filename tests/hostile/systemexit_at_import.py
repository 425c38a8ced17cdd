"""Raises SystemExit while being imported."""

raise SystemExit(7)

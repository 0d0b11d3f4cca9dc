"""Helpers shared by the tests: synthetic meshes, hand-made passes, cells, planned samples."""

from pathlib import Path

#: the shared folder beside the repository (the paper, the coverage model, real data)
SHARED = Path(__file__).resolve().parents[2].parent / "shared"

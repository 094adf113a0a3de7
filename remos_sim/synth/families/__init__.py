"""Interaction families: one module each, defining ``NAME``, ``MIN_SECONDS`` and ``build(ctx) -> Scene``."""

from __future__ import annotations

import importlib

# Registry order is part of the seed derivation of a data set (family of clip i): append only.
FAMILY_MODULES = (
    "handshake",
    "high_five",
    "push",
    "dance",
    "spar",
    "pull",
    "shadow_walk",
    "shoulder_touch",
    "handover",
    "hold_hands_walk",
)


def family_module(name: str):
    return importlib.import_module(f"{__name__}.{name}")

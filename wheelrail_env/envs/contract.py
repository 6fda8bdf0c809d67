"""The Gymnasium contract that the single and the native vector environments both enforce: what a seed may be
and which render modes exist. Each breach is a typed error naming what was wrong (docs/environments.md,
"Failure modes")."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import InputShapeError, RenderModeError


def check_render_mode(render_mode: str | None, modes: list[str]) -> str | None:
    """``render_mode`` if it is None or one of ``modes``; gymnasium's Error otherwise."""
    if render_mode is not None and render_mode not in modes:
        raise RenderModeError(f"render_mode must be one of {modes} or None, got {render_mode!r}")
    return render_mode


def check_seed(seed: Any) -> int | None:
    """``seed`` as a Python int (numpy integers included) or None; InputShapeError for anything else, True and
    False included (a bool is an int to Python, but never meant as a seed)."""
    if seed is None:
        return None
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputShapeError(f"seed must be a non-negative integer or None, got {seed!r}")
    return int(seed)

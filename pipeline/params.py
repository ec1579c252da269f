"""Reading `params.yaml`, the single source of every pipeline parameter."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

DEFAULT_PARAMS = Path("params.yaml")


def load_params(path: str | Path = DEFAULT_PARAMS) -> dict[str, Any]:
    """Load the parameter file; a missing or malformed file is an error naming it."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(
            f"parameter file {path} not found (run from the repository root or pass --params)"
        )
    with path.open() as handle:
        params = yaml.safe_load(handle)
    if not isinstance(params, dict):
        raise ValueError(f"parameter file {path} must hold a mapping at top level")
    return params


def section(params: dict[str, Any], name: str) -> dict[str, Any]:
    """One top-level section of the parameters; missing sections name the key at fault."""
    try:
        value = params[name]
    except KeyError:
        raise KeyError(f"params.yaml has no section {name!r}") from None
    if not isinstance(value, dict):
        raise ValueError(f"params.yaml section {name!r} must be a mapping")
    return value

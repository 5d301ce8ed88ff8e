"""Machine-readable output of the commands' ``--json``: strict JSON on stdout, nothing else there."""

from __future__ import annotations


def json_text(data: object) -> str:
    """JSON for stdout: NaN and infinities as null (strict JSON), numpy scalars as numbers."""
    import json
    import math

    def clean(v: object) -> object:
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {str(k): clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        if hasattr(v, "item") and callable(v.item):  # numpy scalar
            return clean(v.item())
        return v

    return json.dumps(clean(data), indent=2, allow_nan=False, default=str)

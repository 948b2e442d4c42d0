"""How the tool shows things: the one `display_path` of its messages and the one JSON encoder of its output.

`display_path` names a file the way the user can type it back: relative to the working directory when the file
is below it (``corpus/gold.jsonl``, ``scenes/scene03.json``, ``models/lpm.joblib``), else absolute.
`json_default` is the ``default=`` of every ``json.dump`` that may meet numpy values (``--json`` output, the
shell's answers, ``results.json``): arrays become lists, numpy scalars Python numbers; anything else is a
`TypeError` naming its type, as ``json`` itself would raise.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any


def display_path(path: str | os.PathLike[str]) -> str:
    """`path` relative to the working directory when it is below it, else absolute."""
    p = Path(path).resolve()
    try:
        return str(p.relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(p)


def json_default(o: Any) -> Any:
    """``json.dump(..., default=json_default)``: numpy arrays and scalars as JSON values."""
    import numpy as np

    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")

"""Reading back a JSON file the project wrote: one line naming the file and what is wrong
(a ResultError) for a folder, an unreadable, non-UTF-8, empty, truncated or too deeply
nested file, never a traceback from the json module."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from .errors import ResultError


def read_json(path: Path, what: str = "the file") -> Any:
    """The parsed contents of ``path``; ``what`` names the file in the damage message."""
    if path.is_dir():
        raise ResultError(f"{path}: expected a file, found a folder")
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as err:
        raise ResultError(f"{path}: cannot be read ({err.strerror or err})") from None
    except UnicodeDecodeError as err:
        raise ResultError(f"{path}: not UTF-8 text (byte {err.start})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        problem = "empty" if not text.strip() else f"not valid JSON ({err.msg} at line " \
                                                     f"{err.lineno} column {err.colno})"
        raise ResultError(f"{path}: {problem}; {what} is damaged (truncated or edited)") \
            from None
    except RecursionError:
        raise ResultError(f"{path}: not valid JSON (nested too deeply)") from None

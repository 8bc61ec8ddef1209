"""Execute the notebooks under docs/notebooks/ with nbclient (extra mjdob[notebook]), as CI
does: a cell that raises fails the run, with the cell and its error on stderr.

    python scripts/run_notebooks.py [NOTEBOOK ...]

Each runs in its own folder (relative paths as in Jupyter); the executed copy is not
written back (the committed notebooks stay without outputs).
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError

ROOT = Path(__file__).resolve().parents[1]


def run(path: Path, timeout: int = 600) -> float:
    """Execute one notebook; seconds taken."""
    nb = nbformat.read(path, as_version=4)
    start = time.perf_counter()
    NotebookClient(nb, timeout=timeout, kernel_name="python3",
                   resources={"metadata": {"path": str(path.parent)}}).execute()
    return time.perf_counter() - start


def main(argv: list[str]) -> int:
    paths = [Path(a) for a in argv] or sorted((ROOT / "docs" / "notebooks").glob("*.ipynb"))
    for path in paths:
        try:
            seconds = run(path)
        except CellExecutionError as err:
            print(f"{path}: a cell failed:\n{err}", file=sys.stderr)
            return 1
        print(f"{path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}: "
              f"executed in {seconds:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

"""Executes a notebook from top to bottom in a fresh kernel (``make
notebook``): a cell that raises fails the run with the cell's error, so the
example cannot rot. Runs in a temporary folder; the notebook file is left
unchanged (outputs are not committed)."""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import nbformat
from jupyter_client import KernelManager
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError


def main(path: str) -> int:
    nb = nbformat.read(path, as_version=4)
    with tempfile.TemporaryDirectory() as work:
        # a local kernel over IPC sockets in the work folder (not TCP)
        km = KernelManager(kernel_name="python3", transport="ipc", ip=str(Path(work) / "kernel"))
        client = NotebookClient(nb, km=km, timeout=600, resources={"metadata": {"path": work}})
        try:
            client.execute()
        except CellExecutionError as e:
            print(f"{path}: a cell failed:\n{e}", file=sys.stderr)
            return 1
        finally:
            if km.has_kernel:
                km.shutdown_kernel(now=True)
    cells = sum(c.cell_type == "code" for c in nb.cells)
    print(f"{path}: {cells} code cells executed")
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 2 or not Path(sys.argv[1]).is_file():
        sys.exit("usage: run_notebook.py NOTEBOOK.ipynb")
    sys.exit(main(sys.argv[1]))

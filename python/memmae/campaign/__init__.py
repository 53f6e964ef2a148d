"""Monte Carlo campaigns: random fault scenarios, detection statistics.

A run is a 120 s flight (slew, pointing or sinusoid; 3-wheel triad or
4-wheel pyramid) with zero to two faulty wheels, each fault a window, an
intermittent pair of windows or persistent to the end of the run; or, with
probability ``LONG_SHARE``, a healthy run of ``LONG_DURATION`` s. The
estimators get a mismatched model: inertia off by up to 10 %, a gyro bias,
and friction off by up to ``FRICTION_ERROR`` (the plant's is the model's
times ``1 + delta``). Every fault is scored for observability from the
simulator's truth (:func:`memmae.metrics.observability`).

Each run ``i`` of a campaign with seed ``S`` is generated from its own
generator ``numpy.random.default_rng([S, i])``, so a run's scenario, its
simulation seed and its results depend only on ``(S, i)``: not on the number
of workers, the chunking, the scheduler or an interruption. Runs are computed
in chunks; each finished chunk is written to ``DIR/parts/`` at once, so an
interrupted campaign keeps what it finished and ``resume=True`` computes only
the missing chunks. ``DIR/runs.parquet`` is the concatenation ordered by run
index and method, written part by part; with ``collect=False`` (the
command line) no rows are held in memory and the summary is accumulated
from ``runs.parquet`` in slices (:func:`write_outputs_from`), so memory does
not grow with the table: what is kept is the summary's per-fault numbers
(about 1.4 MB per 1000 runs).

Execution is local by default (a process pool on all cores, at most two
chunks per worker in flight) or on a Dask ``distributed`` cluster
(``scheduler="tcp://host:port"`` or a ``Client``), where every chunk is a
task with retries; a lost worker's chunks are recomputed elsewhere, and a
chunk is written once, keyed by its first run index.
"""

from __future__ import annotations

from .evaluation import CAUSE_OF_KIND, ROC_RATES, evaluate, run_chunk
from .executors import CHUNK, METHODS, run
from .scenarios import DURATION, FRICTION_ERROR, LONG_DURATION, LONG_SHARE, RunSpec, generate
from .summary import Summary, summarize, summarize_file, write_outputs, write_outputs_from

__all__ = [
    "CAUSE_OF_KIND",
    "CHUNK",
    "DURATION",
    "FRICTION_ERROR",
    "LONG_DURATION",
    "LONG_SHARE",
    "METHODS",
    "ROC_RATES",
    "RunSpec",
    "Summary",
    "evaluate",
    "generate",
    "run",
    "run_chunk",
    "summarize",
    "summarize_file",
    "write_outputs",
    "write_outputs_from",
]

"""Where the runs are computed: a local process pool or a Dask
``distributed`` cluster, chunk by chunk, each finished chunk written to
``DIR/parts/`` at once so an interrupted campaign can resume."""

from __future__ import annotations

import os
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

from ..errors import InputError
from .evaluation import run_chunk

__all__ = ["CHUNK", "METHODS", "run"]

CHUNK = 10
METHODS = ("memmae", "emmae")


def _chunks(runs: int, size: int) -> list[tuple[int, int]]:
    return [(s, min(s + size, runs)) for s in range(0, runs, size)]


def _part_path(out: Path, start: int) -> Path:
    return out / "parts" / f"chunk-{start:09d}.parquet"


def _write_part(out: Path, start: int, rows: list[dict[str, Any]]) -> None:
    import pandas as pd

    path = _part_path(out, start)
    tmp = path.with_suffix(".tmp")
    pd.DataFrame(rows).to_parquet(tmp, index=False)
    os.replace(tmp, path)  # a part is either complete or absent


def _local(
    todo: list[tuple[int, int]], seed: int, methods: tuple[str, ...], workers: int, fdir: bool
) -> Iterator[tuple[int, list]]:
    with ProcessPoolExecutor(max_workers=workers) as pool:
        pending: dict[Any, int] = {}
        # a deque: a million-run campaign has 100,000 chunks to hand out
        queue = deque(todo)
        try:
            while queue or pending:
                while queue and len(pending) < 2 * workers:
                    start, stop = queue.popleft()
                    pending[pool.submit(run_chunk, seed, start, stop, methods, fdir)] = start
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    start = pending.pop(fut)
                    yield start, fut.result()
        except BaseException:
            for fut in pending:
                fut.cancel()
            raise


#: Seconds to wait for a Dask scheduler.
CONNECT_TIMEOUT = 10.0


def _connect(client_class: Any, address: str) -> Any:
    try:
        return client_class(address, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError, ValueError) as e:
        why = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise InputError(
            f"--scheduler: cannot reach the Dask scheduler at {address} "
            f"within {CONNECT_TIMEOUT:g} s ({why})"
        ) from None


def _import_distributed() -> None:
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise InputError(
            "--scheduler: Dask's distributed package is not installed; "
            "install it with: pip install 'memmae[cluster]'"
        ) from None


#: The file that records a campaign's parameters in its folder.
PARAMETERS = "campaign.json"


def _parameters(
    runs: int, seed: int, methods: tuple[str, ...], chunk: int, fdir: bool
) -> dict[str, Any]:
    from .. import FILTER_SCALAR, __version__

    return {
        "runs": runs,
        "seed": seed,
        "methods": list(methods),
        "chunk": chunk,
        "fdir": fdir,
        "memmae_version": __version__,
        "filter_scalar": FILTER_SCALAR,
    }


def _check_resume(out: Path, params: dict[str, Any]) -> None:
    import json

    path = out / PARAMETERS
    parts = list((out / "parts").glob("chunk-*.parquet"))
    if not path.exists():
        if parts:
            raise InputError(
                f"--resume: {out} has finished chunks but no {PARAMETERS}, so what they "
                "were computed with cannot be checked; start a new --out"
            )
        return
    try:
        recorded = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise InputError(f"--resume: {path} cannot be read ({e})") from None
    for key, value in params.items():
        # campaigns recorded before the key existed were all f64
        was = recorded.get(key, "f64" if key == "filter_scalar" else None)
        if was != value:
            shown = ",".join(value) if isinstance(value, list) else value
            was = ",".join(was) if isinstance(was, list) else was
            raise InputError(
                f"--resume: {out} holds a campaign with {key} = {was}, not {shown}; "
                "rerun with the same parameters or start a new --out"
            )


def _dask(
    todo: list[tuple[int, int]],
    seed: int,
    methods: tuple[str, ...],
    scheduler: Any,
    fdir: bool,
) -> Iterator[tuple[int, list]]:
    from distributed import Client, as_completed

    client = scheduler if isinstance(scheduler, Client) else _connect(Client, scheduler)
    try:
        window = max(2 * sum(client.nthreads().values()), 2)
        queue = deque(todo)

        def submit(start: int, stop: int) -> Any:
            return client.submit(
                run_chunk,
                seed,
                start,
                stop,
                methods,
                fdir,
                key=f"memmae-campaign-{seed}-{start}-{stop}",
                retries=5,
                pure=False,
            )

        ac = as_completed()
        while queue and ac.count() < window:
            ac.add(submit(*queue.popleft()))
        for fut in ac:
            start = int(fut.key.split("-")[-2])
            rows = fut.result()
            fut.release()
            yield start, rows
            if queue:
                ac.add(submit(*queue.popleft()))
    finally:
        if not isinstance(scheduler, Client):
            client.close()


def run(
    runs: int,
    seed: int = 0,
    methods: Sequence[str] = METHODS,
    workers: int | None = None,
    scheduler: Any = None,
    out: str | Path | None = None,
    resume: bool = False,
    progress: bool = False,
    on_chunk: Callable[[int], None] | None = None,
    chunk: int = CHUNK,
    fdir: bool = False,
    collect: bool = True,
) -> Any:
    """Runs a campaign; returns the ``runs`` table as a pandas DataFrame
    (``collect=False``: returns ``None`` and holds no rows in memory: the
    table is only on disk, which needs ``out``; the command line's way, for
    campaigns of any size).

    With ``out``, the parameters are recorded in ``out/campaign.json``,
    each finished chunk is written under ``out/parts`` and the table to
    ``out/runs.parquet``; ``resume`` reuses finished chunks after checking
    that they were computed with the same parameters (runs, seed, methods,
    chunk size, memmae version), and refuses otherwise, naming the one
    that differs.
    ``on_chunk(start)`` is called after each chunk is stored (tests use it to
    interrupt or kill workers).
    """
    import pandas as pd

    if runs < 1:
        raise InputError(f"runs: must be at least 1, got {runs}")
    methods = tuple(methods)
    for m in methods:
        if m not in METHODS:
            raise InputError(f"methods: unknown method {m!r} (expected memmae or emmae)")
    workers = workers or os.cpu_count() or 1
    if chunk < 1:
        raise InputError(f"chunk: must be at least 1, got {chunk}")
    if not collect and out is None:
        raise InputError("collect: False keeps the table only on disk, so it needs out")
    if scheduler is not None and isinstance(scheduler, str):
        _import_distributed()
    chunks = _chunks(runs, chunk)
    # the finished chunks' rows (with collect=False: empty lists, the rows
    # are on disk only)
    results: dict[int, list[dict[str, Any]]] = {}
    out_dir = Path(out) if out is not None else None
    if out_dir is not None:
        import json

        params = _parameters(runs, seed, methods, chunk, fdir)
        (out_dir / "parts").mkdir(parents=True, exist_ok=True)
        if resume:
            _check_resume(out_dir, params)
        (out_dir / PARAMETERS).write_text(json.dumps(params, indent=2) + "\n")
        if resume:
            for start, _ in chunks:
                part = _part_path(out_dir, start)
                if part.exists():
                    results[start] = pd.read_parquet(part).to_dict("records") if collect else []
        else:
            for p in (out_dir / "parts").glob("chunk-*.parquet"):
                p.unlink()
    todo = [c for c in chunks if c[0] not in results]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(
            total=runs,
            initial=sum(b - a for a, b in chunks if a in results),
            unit="run",
            disable=None,
        )
    source = (
        _dask(todo, seed, methods, scheduler, fdir)
        if scheduler is not None
        else _local(todo, seed, methods, workers, fdir)
    )
    sizes = dict(chunks)
    for start, rows in source:
        if start in results:  # a retried task finishing twice: keep the first
            continue
        results[start] = rows if collect else []
        if out_dir is not None:
            _write_part(out_dir, start, rows)
        if bar is not None:
            bar.update(sizes[start] - start)
        if on_chunk is not None:
            on_chunk(start)
    if bar is not None:
        bar.close()
    if out_dir is not None:
        _concatenate(out_dir, [start for start, _ in chunks])
    if not collect:
        return None
    frame = pd.DataFrame([r for start in sorted(results) for r in results[start]])
    return frame.sort_values(["run", "method"], kind="stable").reset_index(drop=True)


#: Rows of ``runs.parquet`` written at a time (one row group).
ROW_GROUP = 5_000


def _concatenate(out: Path, starts: list[int]) -> None:
    """``out/runs.parquet`` from the parts in run order, streamed: a few
    parts in memory at a time. Each part's rows are ordered by run and
    method (stable), as the table in memory is; a column that is empty
    (null) in some parts takes the type it has in the others."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    paths = [_part_path(out, start) for start in sorted(starts)]
    schema = pa.unify_schemas(
        [pq.read_schema(p).remove_metadata() for p in paths], promote_options="permissive"
    )
    tmp = out / ".runs.tmp.parquet"
    with pq.ParquetWriter(tmp, schema) as writer:
        pending: list[Any] = []
        rows = 0
        for i, p in enumerate(paths):
            t = pq.read_table(p).replace_schema_metadata(None)
            t = t.sort_by([("run", "ascending"), ("method", "ascending")])
            pending.append(t.select(schema.names).cast(schema))
            rows += t.num_rows
            if rows >= ROW_GROUP or i == len(paths) - 1:
                writer.write_table(pa.concat_tables(pending))
                pending, rows = [], 0
    os.replace(tmp, out / "runs.parquet")

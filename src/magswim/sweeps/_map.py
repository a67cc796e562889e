"""``sweeps.map``: evaluate a function over a labelled parameter grid, in parallel, resumably."""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Mapping
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._store import (
    Layout,
    NpzStore,
    OutputSpec,
    ZarrStore,
    have_zarr,
    open_store,
    stored_outputs,
)

__all__ = ["map", "SweepResult", "SweepError", "SCHEDULERS"]

SCHEDULERS = ("processes", "serial", "local", "tcp://HOST:PORT")


class SweepError(RuntimeError):
    """A sweep task failed (the cells finished before it stay in the store)."""


# ---------------------------------------------------------------------------- result
@dataclass(frozen=True, eq=False)
class SweepResult:
    """Plain-NumPy sweep result (returned when xarray is not installed).

    Attributes
    ----------
    dims : tuple of str
    coords : dict name -> 1-D array
    data : dict name -> array ``(*grid shape, *extra shape)``
    extra_dims : dict name -> tuple of extra dim names
    done : bool array of the grid shape
    attrs : dict
    """

    dims: tuple
    coords: dict
    data: dict
    extra_dims: dict
    done: np.ndarray
    attrs: dict

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[name]

    def to_dataset(self):
        """The same as an ``xarray.Dataset`` (needs xarray)."""
        import xarray as xr

        dv = {k: ((*self.dims, *self.extra_dims[k]), v) for k, v in self.data.items()}
        dv["cell_done"] = (self.dims, self.done)
        return xr.Dataset(dv, coords=self.coords, attrs=self.attrs)


def _result(layout: Layout, arrays: dict, done: np.ndarray, attrs: dict):
    res = SweepResult(layout.dims, {d: np.asarray(layout.coords[d]) for d in layout.dims}, arrays,
                      {k: tuple(s.dims) for k, s in layout.outputs.items()}, done, attrs)
    try:
        import xarray  # noqa: F401
    except ImportError:
        return res
    ds = res.to_dataset()
    for k, s in layout.outputs.items():
        ds[k].attrs.update(dict(s.attrs))
    return ds


# ---------------------------------------------------------------------------- tasks
@dataclass(frozen=True, eq=False)
class _Task:
    func: Callable
    layout: Layout
    cid: tuple
    store_path: str | None
    backend: str


def _cell_arrays(layout: Layout, cid: tuple) -> dict:
    reg = layout.region(cid)
    axes = [np.asarray(layout.coords[d])[r] for d, r in zip(layout.dims, reg, strict=True)]
    grids = np.meshgrid(*axes, indexing="ij")
    return dict(zip(layout.dims, grids, strict=True))


def _call(func: Callable, layout: Layout, cid: tuple) -> dict:
    """Run ``func`` on one chunk and check its outputs against the schema."""
    cells = _cell_arrays(layout, cid)
    shape = next(iter(cells.values())).shape
    out = func(**cells, **layout.static)
    if not isinstance(out, Mapping):
        raise TypeError(f"sweep function {layout.func} must return a mapping of output name to "
                        f"array, got {type(out).__name__}")
    data = {}
    for name, spec in layout.outputs.items():
        if name not in out:
            raise KeyError(f"sweep function {layout.func} did not return output {name!r}")
        arr = np.asarray(out[name])
        want = (*shape, *spec.shape)
        if arr.shape != want:
            try:
                arr = np.broadcast_to(arr, want)
            except ValueError as exc:
                raise ValueError(f"output {name!r} of {layout.func} has shape {arr.shape}, "
                                 f"expected {want}") from exc
        data[name] = np.ascontiguousarray(arr.astype(spec.dtype, copy=False))
    return data


def _store_for(layout: Layout, path: str, backend: str):
    return (ZarrStore if backend == "zarr" else NpzStore)(Path(path), layout)


def _run_task(task: _Task):
    """Worker entry point: compute a chunk, write its region (when the store is shared) and
    return ``(cid, data or None)``."""
    if os.environ.get("MAGSWIM_SWEEP_TEST_CRASH_DIR"):
        _test_crash_hook(task)
    data = _call(task.func, task.layout, task.cid)
    if task.store_path is not None:
        _store_for(task.layout, task.store_path, task.backend).write(task.cid, data)
        return task.cid, None
    return task.cid, data


def _test_crash_hook(task: _Task) -> None:
    """Fault injection for the test-suite: with ``MAGSWIM_SWEEP_TEST_CRASH_DIR`` set, the first
    attempt at each chunk listed in ``$DIR/crash`` (one ``i_j`` per line) kills its worker
    process with ``os._exit`` (no cleanup, like an OOM kill); a marker file makes the second
    attempt succeed."""
    d = Path(os.environ["MAGSWIM_SWEEP_TEST_CRASH_DIR"])
    name = "_".join(str(i) for i in task.cid)
    spec = d / "crash"
    if not spec.exists() or name not in spec.read_text().split():
        return
    marker = d / f"crashed-{name}"
    if marker.exists():
        return
    marker.write_text(str(os.getpid()))
    os._exit(17)


def _worker_init(threads: int) -> None:
    try:
        import numba

        # numba.config sets its options at import time, so its types do not list them
        available = numba.config.NUMBA_NUM_THREADS  # type: ignore[attr-defined]
        numba.set_num_threads(max(1, min(threads, available)))
    except Exception:  # pragma: no cover - numba missing or already configured
        pass


# ---------------------------------------------------------------------------- validation
def _check_coords(coords) -> tuple[tuple, dict]:
    if not isinstance(coords, Mapping) or not coords:
        raise ValueError(f"coords must be a non-empty mapping of name -> 1-D array, got {coords!r}")
    dims, out = [], {}
    for name, values in coords.items():
        if not isinstance(name, str) or not name.isidentifier():
            raise ValueError(f"coords names must be identifiers, got {name!r}")
        arr = np.asarray(values)
        if arr.ndim != 1 or arr.size == 0:
            raise ValueError(f"coords[{name!r}] must be a non-empty 1-D array, got shape "
                             f"{arr.shape}")
        if arr.dtype.kind in "fc" and not np.all(np.isfinite(arr)):
            raise ValueError(f"coords[{name!r}] must be finite, got {arr.tolist()[:8]}")
        if arr.dtype.kind not in "biufcUS":
            raise ValueError(f"coords[{name!r}] must be numbers or strings, got dtype {arr.dtype}")
        if len(np.unique(arr)) != arr.size:
            raise ValueError(f"coords[{name!r}] must not repeat values")
        dims.append(name)
        out[name] = arr
    return tuple(dims), out


def _check_chunks(chunks, dims: tuple, shape: tuple, workers: int) -> tuple:
    if chunks is None:
        # about four tasks per worker, at least one cell per task
        n = int(np.prod(shape))
        target = max(1, math.ceil(n / max(1, 4 * workers)))
        out = []
        left = target
        for s in reversed(shape):
            c = max(1, min(s, left))
            out.append(c)
            left = max(1, left // c)
        return tuple(reversed(out))
    if isinstance(chunks, int | np.integer) and not isinstance(chunks, bool):
        chunks = {d: int(chunks) for d in dims}
    if not isinstance(chunks, Mapping):
        raise ValueError(f"chunks must be None, an int or a mapping dim -> int, got {chunks!r}")
    unknown = set(chunks) - set(dims)
    if unknown:
        raise ValueError(f"chunks names unknown dims {sorted(unknown)}; dims are {list(dims)}")
    out = []
    for d, s in zip(dims, shape, strict=True):
        c = chunks.get(d, s)
        if isinstance(c, bool) or not isinstance(c, int | np.integer) or c < 1:
            raise ValueError(f"chunks[{d!r}] must be an integer >= 1, got {c!r}")
        out.append(int(min(c, s)))
    return tuple(out)


def _check_scheduler(scheduler):
    if scheduler is None:
        return "processes"
    if isinstance(scheduler, str):
        if scheduler in ("processes", "serial", "local"):
            return scheduler
        if scheduler.startswith("tcp://"):
            hostport = scheduler[len("tcp://"):]
            host, _, port = hostport.rpartition(":")
            if not host or not port.isdigit() or not 0 < int(port) < 65536:
                raise ValueError(f"scheduler must look like 'tcp://HOST:PORT' with a port in "
                                 f"1..65535, got {scheduler!r}")
            return scheduler
        raise ValueError(f"scheduler must be one of None, 'processes', 'serial', 'local' or "
                         f"'tcp://HOST:PORT', got {scheduler!r}")
    if type(scheduler).__name__ == "Client" and hasattr(scheduler, "submit"):
        return scheduler
    raise ValueError(f"scheduler must be a string or a distributed.Client, got "
                     f"{type(scheduler).__name__}")


def _import_distributed():
    try:
        import distributed
    except ImportError as exc:
        raise ImportError(
            "a Dask scheduler ('local' or 'tcp://HOST:PORT') needs the optional dependency "
            "dask[distributed]; install it with pip install 'magswim[cluster]' or use "
            "scheduler='processes'"
        ) from exc
    return distributed


def _connect(scheduler, workers: int, connect_timeout: float):
    """``(client, cleanup)`` for a Dask scheduler; raises ValueError when unreachable."""
    distributed = _import_distributed()
    if not isinstance(scheduler, str):
        return scheduler, lambda: None
    if scheduler == "local":
        cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1,
                                           processes=True, dashboard_address=None)
        client = distributed.Client(cluster)

        def cleanup():
            client.close()
            cluster.close()

        return client, cleanup
    try:
        client = distributed.Client(scheduler, timeout=f"{connect_timeout}s")
    except (OSError, TimeoutError) as exc:
        raise ValueError(f"scheduler {scheduler!r} is unreachable (no Dask scheduler answered "
                         f"within {connect_timeout:g} s): {exc}") from exc
    return client, client.close


# ---------------------------------------------------------------------------- map
def map(  # noqa: A001 - the public name is part of the API (sweeps.map)
    func: Callable,
    coords: Mapping,
    *,
    store: str | os.PathLike | None = None,
    static: Mapping | None = None,
    outputs: Mapping | None = None,
    chunks=None,
    scheduler=None,
    max_workers: int | None = None,
    worker_threads: int = 1,
    progress: Callable[[int, int], None] | None = None,
    retries: int = 2,
    backend: str = "auto",
    overwrite: bool = False,
    write: str = "worker",
    attrs: Mapping | None = None,
    connect_timeout: float = 5.0,
):
    """Evaluate ``func`` over the Cartesian grid ``coords``, chunk by chunk, resumably.

    Parameters
    ----------
    func : callable
        ``func(**cells, **static) -> {name: array}``. ``cells`` maps each grid dim to an array of
        the chunk's shape (``numpy.meshgrid(..., indexing="ij")`` of its coordinates), so
        ``func`` can be vectorised over the chunk (one ``simulate_batch`` per chunk). Each output
        has shape ``(*chunk shape, *spec.shape)``. It must be picklable (a module-level
        function) for the process and Dask schedulers.
    coords : mapping str -> 1-D array
        Grid axes in order (dims of the result). Each non-empty, without repeats.
    store : path, optional
        Where results go as they finish: a zarr group (``backend="zarr"``, opens with
        ``xarray.open_zarr``) or an npz-chunk directory (``"npz"``). Re-running with the same
        arguments after an interruption computes only the chunks not yet written. Without a
        store nothing is saved.
    static : mapping, optional
        Constant keyword arguments of ``func`` (JSON-serialisable; part of the sweep identity).
    outputs : mapping name -> OutputSpec | dict | dtype, optional
        Schema of the outputs. Default: inferred by running ``func`` on the first cell (in a
        worker for the process and Dask schedulers).
    chunks : int or mapping dim -> int, optional
        Cells per task along each dim (default: about 4 tasks per worker).
    scheduler : None | "processes" | "serial" | "local" | "tcp://HOST:PORT" | distributed.Client
        ``None``/``"processes"``: a local ``concurrent.futures`` process pool (``max_workers``
        processes, spawned); a worker that dies is replaced and its chunk retried up to
        ``retries`` times. ``"serial"``: in this process. ``"local"``: a Dask ``LocalCluster``;
        ``"tcp://..."``: an existing Dask scheduler (the store path must be reachable from the
        workers, or pass ``write="client"``). Dask is imported only for these.
    max_workers : int, optional
        Worker processes (default ``os.cpu_count()``).
    worker_threads : int
        numba threads per worker process.
    progress : callable(done, total), optional
        Called with cell counts at the start (cells already done) and after each chunk.
    retries : int
        Extra attempts per chunk after a worker crash.
    backend : "auto" | "zarr" | "npz"
        ``"auto"``: the existing store's kind, else zarr when xarray and zarr are installed.
    overwrite : bool
        Replace an existing store with a different sweep (default: refuse).
    write : "worker" | "client"
        Who writes a finished chunk to the store: the worker (default; each task writes its own
        region, nothing travels back) or this process.
    attrs : mapping, optional
        Extra attributes of the result.
    connect_timeout : float [s]
        For ``tcp://`` schedulers.

    Returns
    -------
    xarray.Dataset (or :class:`SweepResult` without xarray)
        One variable per output with dims ``(*coords, *extra dims)``, plus ``cell_done``.

    Raises
    ------
    ValueError
        Bad grid, chunks, scheduler string, unreachable scheduler, or a store holding another
        sweep; raised before any work, leaving an existing store untouched.
    ImportError
        Dask or zarr requested but not installed.
    SweepError
        ``func`` raised (or kept killing workers) on some chunk; finished chunks stay stored.
    """
    if not callable(func):
        raise ValueError(f"func must be callable, got {func!r}")
    dims, cvals = _check_coords(coords)
    shape = tuple(len(cvals[d]) for d in dims)
    sched = _check_scheduler(scheduler)
    if max_workers is not None and (isinstance(max_workers, bool) or not isinstance(
            max_workers, int | np.integer) or max_workers < 1):
        raise ValueError(f"max_workers must be an integer >= 1, got {max_workers!r}")
    workers = int(max_workers or os.cpu_count() or 1)
    if isinstance(worker_threads, bool) or not isinstance(worker_threads, int) or \
            worker_threads < 1:
        raise ValueError(f"worker_threads must be an integer >= 1, got {worker_threads!r}")
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise ValueError(f"retries must be an integer >= 0, got {retries!r}")
    if backend not in ("auto", "zarr", "npz"):
        raise ValueError(f"backend must be 'auto', 'zarr' or 'npz', got {backend!r}")
    if write not in ("worker", "client"):
        raise ValueError(f"write must be 'worker' or 'client', got {write!r}")
    if progress is not None and not callable(progress):
        raise ValueError(f"progress must be callable(done, total), got {progress!r}")
    static = dict(static or {})
    overlap = set(static) & set(dims)
    if overlap:
        raise ValueError(f"static parameters {sorted(overlap)} clash with grid dims")
    ch = _check_chunks(chunks, dims, shape, 1 if sched == "serial" else workers)
    # the identity holds the function's qualified name only: the same function imported under
    # another package path (a script vs the test-suite) still resumes its own store
    fname = str(getattr(func, "__qualname__", type(func).__name__))
    fmodule = str(getattr(func, "__module__", "?"))
    specs: dict[str, OutputSpec] | None
    if outputs is not None:
        if not isinstance(outputs, Mapping) or not outputs:
            raise ValueError(f"outputs must be a non-empty mapping, got {outputs!r}")
        specs = {str(k): OutputSpec.coerce(k, v) for k, v in outputs.items()}
    else:
        # resuming: the schema is the stored one (no probe of the function)
        specs = None if (store is None or overwrite) else stored_outputs(store)
    if store is None and backend == "zarr" and not have_zarr():
        raise ImportError("backend='zarr' needs xarray and zarr (pip install 'magswim[cluster]')")

    client, cleanup = (None, lambda: None)
    if not isinstance(sched, str) or sched == "local" or sched.startswith("tcp://"):
        client, cleanup = _connect(sched, workers, connect_timeout)
    pool = _Pool(workers, worker_threads)
    try:
        if specs is None:
            specs = _infer_outputs(func, dims, cvals, ch, static, fname, sched, client, pool)
        layout = Layout(dims, cvals, ch, specs, static, fname)
        st = None
        if store is not None:
            st, _ = open_store(store, layout, backend, overwrite)
        done_ids = st.done_chunks() if st is not None else set()
        arrays = None
        if st is None:
            arrays = {k: np.full((*layout.shape, *s.shape), s.fill, dtype=s.dtype)
                      for k, s in specs.items()}
        todo = [cid for cid in layout.chunk_ids() if cid not in done_ids]
        total = layout.n_cells
        ndone = total - sum(layout.chunk_cells(c) for c in todo)
        if progress is not None:
            progress(ndone, total)
        tic = time.perf_counter()

        def handle(cid, data):
            nonlocal ndone
            if data is not None:
                if st is not None:
                    st.write(cid, data)
                else:
                    reg = layout.region(cid)
                    for k, v in data.items():
                        arrays[k][reg] = v
            ndone += layout.chunk_cells(cid)
            if progress is not None:
                progress(ndone, total)

        def make(cid):
            path = None if (st is None or write == "client") else str(st.path)
            return _Task(func, layout, cid, path, st.backend if st is not None else "none")

        if todo:
            if sched == "serial":
                for cid in todo:
                    try:
                        handle(*_run_task(make(cid)))
                    except Exception as exc:
                        raise SweepError(f"sweep function failed on chunk {cid} "
                                         f"({_describe(layout, cid)}): {exc!r}") from exc
            elif client is None:
                _run_pool(todo, make, handle, layout, pool, retries)
            else:
                _run_dask(todo, make, handle, layout, client, retries)
        if st is not None:
            arrays, done = st.read_all()
        else:
            assert arrays is not None  # filled in memory (above)
            done = np.ones(layout.shape, dtype=bool)
        info = {"store": str(store) if store is not None else "",
                "backend": st.backend if st is not None else "memory",
                "chunks": list(ch), "wall_s": time.perf_counter() - tic,
                "static": __import__("json").dumps(layout.identity()["static"]),
                "func": f"{fmodule}.{fname}", **dict(attrs or {})}
        return _result(layout, arrays, done, info)
    finally:
        pool.discard()
        cleanup()


def _describe(layout: Layout, cid: tuple) -> str:
    reg = layout.region(cid)
    parts = []
    for d, r in zip(layout.dims, reg, strict=True):
        v = np.asarray(layout.coords[d])[r].tolist()
        parts.append(f"{d}={v[0]!r}..{v[-1]!r}" if len(v) > 1 else f"{d}={v[0]!r}")
    return ", ".join(parts)


def _infer_outputs(func, dims, cvals, ch, static, fname, sched, client, pool):
    probe_layout = Layout(dims, {d: cvals[d][:1] for d in dims}, tuple(1 for _ in dims),
                          {}, static, fname)
    task = _Task(func, probe_layout, tuple(0 for _ in dims), None, "none")

    def run_probe(t):
        cells = _cell_arrays(t.layout, t.cid)
        return dict(t.func(**cells, **t.layout.static))

    try:
        if sched == "serial":
            out = run_probe(task)
        elif client is not None:
            out = client.submit(_probe, task, pure=False).result()
        else:
            try:
                out = pool.get().submit(_probe, task).result()
            except BrokenProcessPool:
                pool.discard()
                raise
    except BrokenProcessPool as exc:
        raise SweepError("the worker died while probing the output schema on the first cell; "
                         "pass outputs=... to skip the probe") from exc
    except Exception as exc:
        raise SweepError(f"sweep function failed on the first cell: {exc!r}") from exc
    specs = {}
    for name, v in out.items():
        arr = np.asarray(v)
        extra = arr.shape[len(dims):]
        specs[str(name)] = OutputSpec(tuple(f"{name}_dim{i}" for i in range(len(extra))),
                                      tuple(int(s) for s in extra), arr.dtype.name)
    if not specs:
        raise SweepError("sweep function returned no outputs on the first cell")
    return specs


def _probe(task: _Task) -> dict:
    cells = _cell_arrays(task.layout, task.cid)
    return {k: np.asarray(v) for k, v in task.func(**cells, **task.layout.static).items()}


class _Pool:
    """A spawned process pool, (re)created on demand (a pool whose worker died is broken)."""

    def __init__(self, workers: int, threads: int):
        self.workers = workers
        self.threads = threads
        self._ex: ProcessPoolExecutor | None = None

    def get(self) -> ProcessPoolExecutor:
        if self._ex is None:
            import multiprocessing as mp

            self._ex = ProcessPoolExecutor(self.workers, mp_context=mp.get_context("spawn"),
                                           initializer=_worker_init, initargs=(self.threads,))
        return self._ex

    def discard(self) -> None:
        if self._ex is not None:
            self._ex.shutdown(wait=True, cancel_futures=True)
            self._ex = None


def _run_pool(todo, make, handle, layout, pool: _Pool, retries):
    pending = list(todo)
    attempts = {cid: 0 for cid in todo}
    while pending:
        broken = False
        ex = pool.get()
        futs = {ex.submit(_run_task, make(cid)): cid for cid in pending}
        left = set(futs)
        while left and not broken:
            finished, left = wait(left, return_when=FIRST_COMPLETED)
            for fut in finished:
                cid = futs[fut]
                exc = fut.exception()
                if exc is None:
                    handle(*fut.result())
                    pending.remove(cid)
                elif isinstance(exc, BrokenProcessPool):
                    broken = True
                else:
                    for f in left:
                        f.cancel()
                    raise SweepError(f"sweep function failed on chunk {cid} "
                                     f"({_describe(layout, cid)}): {exc!r}") from exc
        if broken:
            # harvest what finished before the pool broke, then retry the rest on a new pool
            for fut in left:
                if fut.done() and not fut.cancelled() and fut.exception() is None:
                    handle(*fut.result())
                    pending.remove(futs[fut])
            pool.discard()
            for cid in pending:
                attempts[cid] += 1
            if pending:
                worst = max(pending, key=lambda c: attempts[c])
                if attempts[worst] > retries:
                    raise SweepError(
                        f"worker processes died {attempts[worst]} times while chunk {worst} "
                        f"({_describe(layout, worst)}) was pending; giving up after "
                        f"retries={retries} (finished chunks are kept in the store)"
                    )


def _run_dask(todo, make, handle, layout, client, retries):
    distributed = _import_distributed()
    futs = {}
    for cid in todo:
        key = f"magswim-sweep-{abs(hash((layout.func, cid, id(layout))))}-" + "_".join(
            str(i) for i in cid)
        futs[client.submit(_run_task, make(cid), key=key, pure=False, retries=retries)] = cid
    try:
        for fut in distributed.as_completed(list(futs)):
            cid = futs[fut]
            try:
                handle(*fut.result())
            except Exception as exc:
                raise SweepError(f"sweep function failed on chunk {cid} "
                                 f"({_describe(layout, cid)}): {exc!r}") from exc
    finally:
        for fut in futs:
            if not fut.done():
                fut.cancel()

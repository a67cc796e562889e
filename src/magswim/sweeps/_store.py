"""Storage of sweep results, one region per task, with resume semantics.

Two backends share one interface:

* :class:`ZarrStore` (needs ``zarr`` and ``xarray``): a zarr group that ``xarray.open_zarr``
  reads as a labelled Dataset. Each output variable has dims ``(*grid dims, *extra dims)`` and is
  chunked exactly like the task grid along the grid dims (one chunk along the extra dims), so a
  task writes whole chunks of its own and no two tasks touch the same chunk file. A boolean
  variable ``cell_done`` (same chunking) is written *after* the data of a task: a task killed
  mid-write leaves ``cell_done`` False and is recomputed on resume.
* :class:`NpzStore` (no extra dependencies): a directory with ``sweep.json`` (coordinates,
  schema, static parameters) and one ``chunks/c<i>_<j>...npz`` file per task, written to a
  temporary name and moved into place with ``os.replace`` (atomic on POSIX), so a chunk file
  exists only when complete.

Both store the sweep's *identity* (coordinates, chunking, schema, static parameters, function
name); opening an existing store with a different identity raises ValueError and leaves it
untouched.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, cast

import numpy as np

from .._json import jsonable

if TYPE_CHECKING:
    from zarr import Array

__all__ = ["OutputSpec", "Layout", "ZarrStore", "NpzStore", "open_store", "have_zarr"]

_FORMAT = "magswim-sweep-1"


def have_zarr() -> bool:
    try:
        import xarray  # noqa: F401
        import zarr  # noqa: F401
    except ImportError:
        return False
    return True


@dataclass(frozen=True)
class OutputSpec:
    """Schema of one output variable of a sweep cell.

    Attributes
    ----------
    dims : tuple of str
        Names of the extra dimensions of the per-cell value (``()`` for a scalar).
    shape : tuple of int
        Sizes of those dimensions.
    dtype : str
        NumPy dtype string (``"float64"``, ``"complex128"``, ``"int64"``, ``"bool"``).
    attrs : dict
        Metadata (e.g. ``{"units": "m"}``).
    """

    dims: tuple = ()
    shape: tuple = ()
    dtype: str = "float64"
    attrs: tuple = ()

    def __post_init__(self):
        if len(self.dims) != len(self.shape):
            raise ValueError(f"OutputSpec dims {self.dims} and shape {self.shape} differ in length")
        np.dtype(self.dtype)

    @property
    def fill(self):
        k = np.dtype(self.dtype).kind
        if k in "fc":
            return np.nan
        if k == "b":
            return False
        return -1

    def to_json(self) -> dict:
        return {"dims": list(self.dims), "shape": [int(s) for s in self.shape],
                "dtype": np.dtype(self.dtype).str, "attrs": dict(self.attrs)}

    @classmethod
    def from_json(cls, d: dict) -> OutputSpec:
        return cls(tuple(d["dims"]), tuple(int(s) for s in d["shape"]), np.dtype(d["dtype"]).name,
                   tuple(sorted(d.get("attrs", {}).items())))

    @classmethod
    def coerce(cls, name: str, spec) -> OutputSpec:
        """From an OutputSpec, a dict ``{"dims", "shape", "dtype", "attrs"}`` or a dtype."""
        if isinstance(spec, OutputSpec):
            return spec
        if isinstance(spec, dict):
            unknown = set(spec) - {"dims", "shape", "dtype", "attrs"}
            if unknown:
                raise ValueError(f"outputs[{name!r}] has unknown keys {sorted(unknown)}")
            return cls(tuple(spec.get("dims", ())), tuple(int(s) for s in spec.get("shape", ())),
                       np.dtype(spec.get("dtype", "float64")).name,
                       tuple(sorted(dict(spec.get("attrs", {})).items())))
        try:
            return cls(dtype=np.dtype(spec).name)
        except TypeError as exc:
            raise ValueError(f"outputs[{name!r}] must be an OutputSpec, a dict or a dtype, "
                             f"got {spec!r}") from exc


@dataclass(frozen=True, eq=False)
class Layout:
    """Grid, chunking and schema of a sweep (its identity, with ``static`` and ``func``)."""

    dims: tuple
    coords: dict  # name -> 1-D ndarray
    chunks: tuple  # cells per chunk along each dim
    outputs: dict  # name -> OutputSpec
    static: dict
    func: str

    @property
    def shape(self) -> tuple:
        return tuple(len(self.coords[d]) for d in self.dims)

    @property
    def n_cells(self) -> int:
        return int(np.prod(self.shape))

    @property
    def chunk_grid(self) -> tuple:
        return tuple(-(-n // c) for n, c in zip(self.shape, self.chunks, strict=True))

    def chunk_ids(self) -> list[tuple]:
        return [tuple(int(i) for i in idx) for idx in np.ndindex(*self.chunk_grid)]

    def region(self, cid: tuple) -> tuple[slice, ...]:
        return tuple(slice(i * c, min((i + 1) * c, n))
                     for i, c, n in zip(cid, self.chunks, self.shape, strict=True))

    def chunk_cells(self, cid: tuple) -> int:
        return int(np.prod([s.stop - s.start for s in self.region(cid)]))

    def identity(self) -> dict:
        return {
            "format": _FORMAT,
            "dims": list(self.dims),
            "coords": {d: _json_array(self.coords[d]) for d in self.dims},
            "chunks": [int(c) for c in self.chunks],
            "outputs": {k: v.to_json() for k, v in self.outputs.items()},
            "static": jsonable(self.static),
            "func": self.func,
        }


def _json_array(a: np.ndarray):
    a = np.asarray(a)
    return {"dtype": a.dtype.str, "values": a.tolist()}




def _same_identity(stored: dict, wanted: dict) -> str | None:
    """None when equal, else a description of the first difference."""
    for key in ("format", "dims", "chunks", "func"):
        if stored.get(key) != wanted.get(key):
            return f"{key}: stored {stored.get(key)!r}, requested {wanted.get(key)!r}"
    for d in wanted["dims"]:
        a = np.asarray(stored["coords"][d]["values"])
        b = np.asarray(wanted["coords"][d]["values"])
        if a.shape != b.shape or not np.array_equal(a, b):
            return f"coordinate {d!r} differs from the stored one"
    if stored.get("outputs") != wanted.get("outputs"):
        return f"outputs: stored {stored.get('outputs')}, requested {wanted.get('outputs')}"
    if json.dumps(stored.get("static"), sort_keys=True) != json.dumps(wanted.get("static"),
                                                                         sort_keys=True):
        return f"static parameters: stored {stored.get('static')}, requested {wanted.get('static')}"
    return None


# ---------------------------------------------------------------------------- npz
class NpzStore:
    """Directory of one ``.npz`` per task (module docstring)."""

    backend = "npz"

    def __init__(self, path: Path, layout: Layout):
        self.path = Path(path)
        self.layout = layout

    @staticmethod
    def is_store(path: Path) -> bool:
        return (Path(path) / "sweep.json").exists()

    @staticmethod
    def read_identity(path: Path) -> dict:
        return json.loads((Path(path) / "sweep.json").read_text())

    def create(self) -> None:
        (self.path / "chunks").mkdir(parents=True, exist_ok=True)
        _atomic_write_text(self.path / "sweep.json", json.dumps(self.layout.identity()))

    def _chunk_path(self, cid: tuple) -> Path:
        return self.path / "chunks" / ("c" + "_".join(str(i) for i in cid) + ".npz")

    def done_chunks(self) -> set:
        return {cid for cid in self.layout.chunk_ids() if self._chunk_path(cid).exists()}

    def write(self, cid: tuple, data: dict) -> None:
        target = self._chunk_path(cid)
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".npz", dir=target.parent)
        try:
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, **data)
            os.replace(tmp, target)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise

    def read_all(self) -> tuple[dict, np.ndarray]:
        lay = self.layout
        arrays = {k: np.full((*lay.shape, *s.shape), s.fill, dtype=s.dtype)
                  for k, s in lay.outputs.items()}
        done = np.zeros(lay.shape, dtype=bool)
        for cid in self.done_chunks():
            reg = lay.region(cid)
            with np.load(self._chunk_path(cid), allow_pickle=False) as z:
                for k in arrays:
                    arrays[k][reg] = z[k]
            done[reg] = True
        return arrays, done


def _atomic_write_text(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", dir=path.parent)
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.replace(tmp, path)


# ---------------------------------------------------------------------------- zarr
class ZarrStore:
    """A zarr group readable by ``xarray.open_zarr`` (module docstring)."""

    backend = "zarr"

    def __init__(self, path: Path, layout: Layout):
        self.path = Path(path)
        self.layout = layout

    @staticmethod
    def is_store(path: Path) -> bool:
        p = Path(path)
        return (p / "zarr.json").exists() or (p / ".zgroup").exists()

    @staticmethod
    def read_identity(path: Path) -> dict:
        import zarr

        g = zarr.open_group(str(path), mode="r")
        raw = g.attrs.get("magswim_sweep")
        if raw is None:
            raise ValueError(f"store {str(path)!r} is a zarr group but not a magswim sweep")
        return json.loads(cast(str, raw))  # written as a JSON string (create)

    def create(self) -> None:
        import xarray as xr

        lay = self.layout
        data_vars = {}
        encoding = {}
        for name, spec in lay.outputs.items():
            shape = (*lay.shape, *spec.shape)
            data_vars[name] = xr.Variable((*lay.dims, *spec.dims),
                                          np.full(shape, spec.fill, dtype=spec.dtype),
                                          attrs=dict(spec.attrs))
            encoding[name] = {"chunks": (*lay.chunks, *spec.shape)}
        data_vars["cell_done"] = xr.Variable(lay.dims, np.zeros(lay.shape, dtype=bool),
                                             attrs={"description": "cell result written"})
        encoding["cell_done"] = {"chunks": lay.chunks}
        coords = {d: np.asarray(lay.coords[d]) for d in lay.dims}
        extra = {}
        for spec in lay.outputs.values():
            for d, n in zip(spec.dims, spec.shape, strict=True):
                extra[d] = np.arange(n)
        ds = xr.Dataset(data_vars, coords={**coords, **extra},
                        attrs={"magswim_sweep": json.dumps(lay.identity()),
                               "static": json.dumps(jsonable(lay.static))})
        # zarr format 2 keeps consolidated metadata standard (``xarray.open_zarr`` opens the
        # store without warnings under zarr-python 2 and 3); the metadata never changes after
        # creation, only chunk files are added
        try:
            ds.to_zarr(str(self.path), mode="w", encoding=encoding, consolidated=True,
                       zarr_format=2)
        except TypeError:  # older xarray without zarr_format
            ds.to_zarr(str(self.path), mode="w", encoding=encoding, consolidated=True)

    def done_chunks(self) -> set:
        import zarr

        g = zarr.open_group(str(self.path), mode="r")
        done = np.asarray(cast("Array", g["cell_done"])[...], dtype=bool)
        out = set()
        for cid in self.layout.chunk_ids():
            if np.all(done[self.layout.region(cid)]):
                out.add(cid)
        return out

    def write(self, cid: tuple, data: dict) -> None:
        import zarr

        g = zarr.open_group(str(self.path), mode="r+")
        reg = self.layout.region(cid)
        # the group's members are the arrays create() wrote
        for k, v in data.items():
            cast("Array", g[k])[reg] = v
        cast("Array", g["cell_done"])[reg] = np.ones([s.stop - s.start for s in reg], dtype=bool)

    def read_all(self) -> tuple[dict, np.ndarray]:
        import zarr

        g = zarr.open_group(str(self.path), mode="r")
        arrays = {k: np.asarray(cast("Array", g[k])[...]) for k in self.layout.outputs}
        return arrays, np.asarray(cast("Array", g["cell_done"])[...], dtype=bool)


def stored_outputs(path) -> dict | None:
    """The output schema of an existing sweep store at ``path`` (None if there is none)."""
    p = Path(path)
    try:
        if NpzStore.is_store(p):
            ident = NpzStore.read_identity(p)
        elif ZarrStore.is_store(p) and have_zarr():
            ident = ZarrStore.read_identity(p)
        else:
            return None
    except (ValueError, OSError, KeyError, json.JSONDecodeError):
        return None
    return {k: OutputSpec.from_json(v) for k, v in ident.get("outputs", {}).items()} or None


def open_store(path, layout: Layout, backend: str, overwrite: bool):
    """Open or create the store at ``path`` for ``layout``.

    Returns ``(store, created)``. Raises ValueError (touching nothing) when the path holds
    something else or a sweep with another identity (unless ``overwrite``).
    """
    p = Path(path)
    kinds = []
    if ZarrStore.is_store(p):
        kinds.append("zarr")
    if NpzStore.is_store(p):
        kinds.append("npz")
    if backend == "auto":
        backend = kinds[0] if kinds else ("zarr" if have_zarr() else "npz")
    if backend == "zarr" and not have_zarr():
        raise ImportError("backend='zarr' needs the optional dependencies xarray and zarr; "
                          "install them with pip install 'magswim[cluster]' or use "
                          "backend='npz'")
    cls = ZarrStore if backend == "zarr" else NpzStore
    store = cls(p, layout)
    if p.exists() and not overwrite:
        if kinds and backend not in kinds:
            raise ValueError(f"store {str(p)!r} is a {kinds[0]} sweep store, requested "
                             f"backend={backend!r}")
        if kinds:
            diff = _same_identity(cls.read_identity(p), layout.identity())
            if diff is not None:
                raise ValueError(
                    f"store {str(p)!r} holds a different sweep ({diff}); pass overwrite=True to "
                    "replace it or choose another path"
                )
            return store, False
        if p.is_file() or any(p.iterdir()):
            raise ValueError(f"store {str(p)!r} exists and is not a magswim sweep store; "
                             "choose an empty or new path")
    if p.exists() and overwrite:
        if p.is_dir():
            shutil.rmtree(p)
        else:
            p.unlink()
    p.parent.mkdir(parents=True, exist_ok=True)
    store.create()
    return store, True

"""sandpack from Python: sphere packs, pore-network permeability, laboratory experiments and
the discrete-element engine.

Everything runs in the same Rust library as the ``sandpack`` command line, so numbers and
error messages are the same. Lengths are metres, stresses pascals, SI throughout.

- :class:`Pack`, :func:`read_pack`, :func:`write_pack`: sphere packs in sandpack's own
  ``x y z r`` text, CSV, YADE text export and LAMMPS/LIGGGHTS data and dump files.
- :func:`permeability`: the directional permeabilities, the √K ellipsoid and the
  permeability tensor of a pack (with their uncertainties where the library reports them).
- :func:`run` and :func:`load_results`: an experiment file (or dict) in, a results folder out,
  read back as NumPy arrays (or a pandas DataFrame), packs and dicts.
- :class:`World`: the engine, stepped from Python the way YADE scripts step ``O.run``.

Errors raise :class:`SandpackError` with the message the command line prints.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Optional, Union

import numpy as np

from ._sandpack import (  # noqa: F401  (re-exported)
    Material,
    Pack,
    SandpackError,
    World,
    __version__,
    pack_formats,
    read_container,
    read_pack,
    write_pack,
)
from . import _sandpack

__all__ = [
    "Material",
    "Pack",
    "Results",
    "SandpackError",
    "World",
    "load_results",
    "pack_formats",
    "permeability",
    "read_container",
    "read_pack",
    "resume",
    "run",
    "write_pack",
]

PathLike = Union[str, "os.PathLike[str]"]


def _arrays(value: Any) -> Any:
    """Turn the JSON report into dicts of NumPy arrays: rectangular lists of numbers become
    arrays; a list of dicts stays a list and gains, one level up, a ``<name>_table`` dict of
    column arrays (every numeric field, so fields added later pass through)."""
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            out[k] = _arrays(v)
            if isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
                out[k + "_table"] = _columns(v)
        return out
    if isinstance(value, list):
        if value and all(_numeric(x) for x in value):
            try:
                return np.asarray(value, dtype=float)
            except ValueError:
                pass
        return [_arrays(x) for x in value]
    return value


def _numeric(x: Any) -> bool:
    if isinstance(x, bool):
        return False
    if isinstance(x, (int, float)) or x is None:
        return True
    return isinstance(x, list) and all(_numeric(y) for y in x)


def _columns(rows: list) -> Dict[str, np.ndarray]:
    cols: Dict[str, np.ndarray] = {}
    for k in rows[0]:
        vals = [r.get(k) for r in rows]
        if all(_numeric(v) for v in vals):
            try:
                cols[k] = np.asarray(vals, dtype=float)
            except ValueError:
                continue
        elif all(isinstance(v, dict) for v in vals):
            for kk, arr in _columns(vals).items():
                cols[f"{k}.{kk}"] = arr
    return cols


def permeability(
    pack: Pack,
    throat: str = "in-face",
    centre: Optional[Any] = None,
    radius: Optional[float] = None,
    reference: Optional[Pack] = None,
    k0: str = "per-direction",
    spheres: str = "centre+6",
    bootstrap: int = 200,
    seed: int = 1,
    solver: str = "shared-pcg",
    conductance: str = "r4-over-d",
    offset_tolerance: float = 1e-6,
) -> Dict[str, Any]:
    """Permeability of `pack` from its Delaunay pore network (``sandpack perm``; the keywords
    are its options and give the same numbers).

    Parameters
    ----------
    pack : Pack
    throat : ``"in-face"`` (default) or ``"tangent-circle"`` (the thesis's literal rule).
    centre : control-sphere centre (3 numbers, m); default the pack's centroid.
    radius : control-sphere radius, m (at least 3 largest radii); default 12 largest radii.
    reference : the undeformed state, a Pack: analysed on the same control spheres and
        regions, it gives K0 for the √(K/K0) ellipsoid and the tensor's K/K0.
    k0 : with a reference, ``"per-direction"`` (K(n)/K0(n), default) or ``"sphere-fit"``
        (the thesis's single K0).
    spheres : control spheres of the uncertainty: ``"centre+6"`` (default), ``"centre+8"``,
        ``"centre"`` or ``"none"`` (no uncertainty).
    bootstrap, seed : bootstrap resamples of the region pairs per sphere, and their seed.
    solver : ``"shared-pcg"`` (default) or ``"cholesky"``.
    conductance : ``"r4-over-d"`` (thesis, default), ``"poiseuille"`` or
        ``"area-hydraulic-radius"``.
    offset_tolerance : relative residual to which the uncertainty's offset spheres are
        solved (the main sphere keeps the solver's own), 0 < t ≤ 0.01.

    Returns
    -------
    dict
        What ``sandpack perm`` writes to ``permeability.json``: ``directions`` (one dict per
        flow direction) with ``directions_table`` (column arrays, e.g. ``k_m2``), ``sphere``
        (isotropic fit), ``ellipsoid`` (principal K/K0 and axes), ``tensor`` (the
        permeability tensor, the headline), ``uncertainty`` (per-sphere estimates and 95 %
        intervals of the tensor and ellipsoid, None with ``spheres="none"``), the control
        volume, network statistics, ``warnings`` and timings. Lists of numbers are NumPy
        arrays.
    """
    if reference is not None and not isinstance(reference, Pack):
        raise TypeError(f"reference: expected a Pack (the undeformed state), got {type(reference).__name__}")
    text = _sandpack.permeability_json(
        pack,
        throat=throat,
        centre=centre,
        radius=radius,
        reference=reference,
        k0=k0,
        spheres=spheres,
        bootstrap=bootstrap,
        seed=seed,
        solver=solver,
        conductance=conductance,
        offset_tolerance=offset_tolerance,
    )
    return _arrays(json.loads(text))


def _absolute_paths(exp: Dict[str, Any]) -> Dict[str, Any]:
    exp = json.loads(json.dumps(exp))  # a deep copy that also rejects non-JSON values early
    spec = exp.get("specimen")
    if isinstance(spec, dict):
        for key in ("pack", "walls"):
            if isinstance(spec.get(key), str):
                spec[key] = os.path.abspath(spec[key])
    return exp


def run(
    experiment: Union[PathLike, Dict[str, Any], None] = None,
    out: PathLike = "results",
    force: bool = False,
    permeability: bool = True,
    checkpoint_every: int = 20000,
) -> "Results":
    """Run an experiment (``sandpack run``) and return its results (:func:`load_results`).

    `experiment` is an experiment file, a dict with the same structure as the TOML file
    (quantities as strings with units, e.g. ``{"consolidation": {"confining": "50 psi"}}``;
    relative ``pack``/``walls`` paths are taken from the current folder), or None for the
    built-in small triaxial test. The GIL is released while it runs.
    """
    if isinstance(experiment, dict):
        try:
            text = _sandpack.experiment_from_json(json.dumps(_absolute_paths(experiment)))
        except TypeError as e:
            raise SandpackError(f"experiment dict: {e}") from None
        fd, tmp = tempfile.mkstemp(prefix="sandpack-experiment-", suffix=".toml")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(text)
            _sandpack.run_file(tmp, os.fspath(out), force, not permeability, checkpoint_every)
        finally:
            os.unlink(tmp)
    else:
        path = None if experiment is None else os.fspath(experiment)
        _sandpack.run_file(path, os.fspath(out), force, not permeability, checkpoint_every)
    return load_results(out)


def resume(folder: PathLike) -> "Results":
    """Continue a killed run from its last checkpoint (``sandpack resume``)."""
    _sandpack.resume(os.fspath(folder))
    return load_results(folder)


@dataclass
class Results:
    """A results folder read back.

    Attributes
    ----------
    folder : Path
    history : numpy structured array (one field per ``history.csv`` column), or a pandas
        DataFrame when pandas is installed and asked for.
    summary : dict (``summary.json``), empty while a run is unfinished.
    snapshots : dict label → Pack (``snapshots/<label>/pack.txt``), in strain order.
    snapshot_info : dict label → dict (``snapshots/<label>/snapshot.json``).
    experiment : the experiment text as run.
    """

    folder: Path
    history: Any
    summary: Dict[str, Any]
    snapshots: Dict[str, Pack] = field(default_factory=dict)
    snapshot_info: Dict[str, Dict[str, Any]] = field(default_factory=dict)
    experiment: str = ""


def _read_history(path: Path, pandas: Optional[bool]) -> Any:
    if pandas is not False:
        try:
            import pandas as pd  # type: ignore
        except ImportError:
            if pandas:
                raise
        else:
            return pd.read_csv(path)
    with open(path, encoding="utf-8") as f:
        header = f.readline().strip().split(",")
        rows = [line.rstrip("\n").split(",") for line in f if line.strip()]
    cols = []
    for k, name in enumerate(header):
        raw = [r[k] for r in rows]
        try:
            cols.append((name, np.asarray(raw, dtype=float)))
        except ValueError:
            cols.append((name, np.asarray(raw, dtype=str)))
    dtype = [(n, c.dtype) for n, c in cols]
    out = np.empty(len(rows), dtype=dtype)
    for n, c in cols:
        out[n] = c
    return out


def load_results(folder: PathLike, pandas: Optional[bool] = None) -> Results:
    """Read a results folder of ``sandpack run``.

    ``pandas=None`` returns the history as a DataFrame when pandas is installed and as a NumPy
    structured array otherwise; ``True``/``False`` force one or the other.
    """
    folder = Path(folder)
    hist = folder / "history.csv"
    if not hist.is_file():
        raise SandpackError(f"{folder}: no history.csv (not a sandpack results folder, or the run has not started)")
    history = _read_history(hist, pandas)
    summary: Dict[str, Any] = {}
    if (folder / "summary.json").is_file():
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    snapshots: Dict[str, Pack] = {}
    info: Dict[str, Dict[str, Any]] = {}
    sdir = folder / "snapshots"
    if sdir.is_dir():
        entries = []
        for d in sdir.iterdir():
            if (d / "pack.txt").is_file():
                meta = {}
                if (d / "snapshot.json").is_file():
                    meta = json.loads((d / "snapshot.json").read_text(encoding="utf-8"))
                    meta.pop("pack", None)  # the spheres are in `snapshots`
                entries.append((float(meta.get("axial_strain", 0.0)), d.name, d, meta))
        for _, name, d, meta in sorted(entries, key=lambda e: (e[0], e[1])):
            snapshots[name] = read_pack(str(d / "pack.txt"))
            info[name] = meta
    exp_text = ""
    if (folder / "experiment.toml").is_file():
        exp_text = (folder / "experiment.toml").read_text(encoding="utf-8")
    return Results(folder, history, summary, snapshots, info, exp_text)

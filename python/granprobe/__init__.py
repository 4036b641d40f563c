"""granprobe: incremental response of 2D granular packings (docs/api.md).

    import granprobe as gp
    s = gp.State.load("q1.40.h5")
    c = gp.moduli(s)                       # dict: C (3, 3) in K_N, C11 ... C33, status
    t = gp.probe(s, set="inplane")         # dict: records (structured array or DataFrame), ...
    f = gp.flow_rule(t["records"])         # dict: alpha_pfd, spread, ...

Units are those of the CLI (lengths in d, stresses in P, 3-vector notation (11, 22, sqrt2*12)).
Bad arguments raise ValueError naming the argument; a solver that does not converge is a
status in the result, not an exception. Solves release the GIL; `progress=` callbacks are
called with a dict, and an exception they raise (KeyboardInterrupt included) ends the solve.
"""

import numpy as _np

from . import _core
from ._core import State, assemble, biaxial, campaign, equilibrate, fit_through_origin, moduli, probe_set

__version__ = _core.__version__
__all__ = ["State", "assemble", "biaxial", "campaign", "equilibrate", "fit_through_origin", "flow_rule",
           "moduli", "probe", "probe_set", "read_probe_table", "table", "yield_normal", "__version__"]

try:  # probe tables as DataFrames when pandas is there
    import pandas as _pd
except ImportError:  # pragma: no cover - Debian's setup has no pandas
    _pd = None

_STRING_COLUMNS = ("state", "label", "solver", "status")


def table(columns, as_dataframe=None):
    """A dict of equal-length columns as a NumPy structured array, or a pandas DataFrame
    (as_dataframe=None: when pandas is importable)."""
    if as_dataframe is None:
        as_dataframe = _pd is not None
    if as_dataframe:
        if _pd is None:
            raise ValueError("as_dataframe: pandas is not installed")
        return _pd.DataFrame({k: _np.asarray(v) for k, v in columns.items()})
    n = len(next(iter(columns.values()))) if columns else 0
    fields = []
    for name, values in columns.items():
        a = _np.asarray(values)
        if name in _STRING_COLUMNS or a.dtype.kind in "OU":
            a = _np.asarray(values, dtype=str) if n else _np.zeros(0, dtype="U1")
        fields.append((name, a))
    out = _np.zeros(n, dtype=[(name, a.dtype) for name, a in fields])
    for name, a in fields:
        out[name] = a
    return out


def _columns(records):
    """Columns of a probe table given as a structured array, a DataFrame or a dict."""
    if isinstance(records, dict):
        return records
    if _pd is not None and isinstance(records, _pd.DataFrame):
        return {k: records[k].to_numpy() for k in records.columns}
    a = _np.asarray(records)
    if a.dtype.names is None:
        raise ValueError("records: expected a probe table (structured array, DataFrame or dict of columns)")
    return {k: (list(a[k]) if k in _STRING_COLUMNS else a[k]) for k in a.dtype.names}


def probe(state, set=None, directions=None, labels=None, amplitudes=range(1, 13), as_dataframe=None, **options):
    """Probe paths from an equilibrated `state` (`granprobe probe`): give a named probe `set`
    (inplane, outofplane, shear, neutral) or `directions`, an (M, 3) array of dsig vectors
    (normalised; optional `labels`). Options as the CLI: base, solver (quasistatic | dem |
    ipopt), tol, polish, slip_threshold, state_id, qs_method, dem_ramp_steps, dem_drag,
    dem_max_steps, progress (called after each direction with a dict).

    Returns a dict: records (the probe table: structured array, or DataFrame with pandas),
    sliding (the per-contact sliding table), stress0 (3,), moduli (3, 3) in P, warnings,
    n_directions, n_failed, status ("converged" | "failures"), seconds."""
    if labels is not None:
        labels = [str(x) for x in labels]
    amplitudes = _np.asarray(list(amplitudes) if isinstance(amplitudes, range) else amplitudes)
    out = _core.probe(state, set=set, directions=directions, labels=labels, amplitudes=amplitudes, **options)
    out["records"] = table(out["records"], as_dataframe)
    out["sliding"] = table(out["sliding"], as_dataframe)
    return out


def read_probe_table(path, as_dataframe=None):
    """A probe table CSV written by `granprobe probe` or `campaign`."""
    return table(_core.read_probe_table(path), as_dataframe)


def flow_rule(records, min_fraction=0.05):
    """The flow-rule direction alpha_PFD (degrees) of the converged in-plane records of a probe
    table, or of an (N, 2) array of plastic increments (deps_p1, deps_p2)."""
    if isinstance(records, _np.ndarray) and records.dtype.names is None:
        return _core.flow_rule_from_plastic(records, min_fraction)
    if isinstance(records, (list, tuple)):
        return _core.flow_rule_from_plastic(records, min_fraction)
    return _core.flow_rule_from_records(_columns(records), min_fraction)


def yield_normal(records=None, alpha=None, magnitude=None, group=None):
    """The yield-criterion normal alpha_NYC (degrees): from the converged in-plane records of a
    probe table (one amplitude group per k), or from arrays alpha, magnitude, group."""
    if records is not None:
        return _core.yield_normal_from_records(_columns(records))
    if alpha is None or magnitude is None or group is None:
        raise ValueError("yield_normal: give records, or alpha, magnitude and group")
    return _core.yield_normal(alpha, magnitude, [int(g) for g in group])

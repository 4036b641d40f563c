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

import json as _json
import os as _os
import subprocess as _subprocess
import sys as _sys

import numpy as _np

from . import _core
from ._core import State, assemble, biaxial, equilibrate, fit_through_origin, moduli, probe_set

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


_CAMPAIGN_TAG = "granprobe-campaign "


def campaign(states, output, progress=None, **options):
    """A probe campaign (`granprobe campaign` without MPI) over the state files `states` into
    the folder `output`: sets (default inplane, outofplane, shear, neutral), engine
    (quasistatic | dem | both), amplitudes, base, tol, slip_threshold, qs_method,
    mixed_parameters, workers (processes, 0: all cores). `progress(done, total, failed)` after
    each task. Returns the summary dict (status "success" | "failures", files, counts).

    The campaign forks its worker processes, and a process that has already factorized a
    matrix carries CHOLMOD's OpenMP thread pool, which does not survive a fork (the workers
    would hang). So the campaign runs in a fresh interpreter of its own, started here; its
    ValueError / RuntimeError are raised here with the same message."""
    args = dict(options, states=[str(x) for x in states], output=str(output))
    if "amplitudes" in args:
        args["amplitudes"] = [float(a) for a in args["amplitudes"]]
    env = dict(_os.environ)
    here = _os.path.dirname(_os.path.dirname(_os.path.abspath(__file__)))
    env["PYTHONPATH"] = here + (_os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    child = _subprocess.Popen([_sys.executable, "-c", "import granprobe; granprobe._campaign_child()"],
                              stdin=_subprocess.PIPE, stdout=_subprocess.PIPE, text=True, env=env)
    result, error = None, None
    try:
        child.stdin.write(_json.dumps(args))
        child.stdin.close()
        for line in child.stdout:
            if not line.startswith(_CAMPAIGN_TAG):
                _sys.stdout.write(line)
                continue
            msg = _json.loads(line[len(_CAMPAIGN_TAG):])
            if msg["kind"] == "progress" and progress is not None:
                progress(*msg["value"])
            elif msg["kind"] == "result":
                result = msg["value"]
            elif msg["kind"] == "error":
                error = msg["value"]
    except BaseException:
        child.kill()
        child.wait()
        raise
    rc = child.wait()
    if error is not None:
        raise (ValueError if error[0] == "ValueError" else RuntimeError)(error[1])
    if result is None:
        raise RuntimeError(f"campaign: the campaign process ended with code {rc} and no result")
    return result


def _campaign_child():
    """The campaign process of campaign(): arguments as JSON on stdin, tagged JSON lines out."""
    def say(kind, value):
        print(_CAMPAIGN_TAG + _json.dumps({"kind": kind, "value": value}), flush=True)
    try:
        args = _json.loads(_sys.stdin.read())
        say("result", _core.campaign(**args, progress=lambda done, total, failed: say("progress", [done, total, failed])))
    except ValueError as e:
        say("error", ["ValueError", str(e)])
    except Exception as e:  # noqa: BLE001 - reported to the caller as RuntimeError
        say("error", ["RuntimeError", f"{type(e).__name__}: {e}"])

"""The ``hmfreduced`` command line.

    hmfreduced simulate  [parameters] [run options] [--json] [--save-state F] [--trajectory F.nc --every DT]
    hmfreduced analytic  [parameters] --regime {1a,1b,2} [--source paper|derived] [--json]   closed forms
    hmfreduced validate  [parameters] [--regime R] [run options] [--json] [--csv F]  full vs reduced vs analytic
    hmfreduced map       [parameters] [run options] --x F=lo:hi:n[:log] --y Kbar=... --out F   regime map
    hmfreduced sweep     [parameters] [run options] --param F=lo:hi:n[:log] [--directions up,down]   hysteresis
    hmfreduced atlas     [parameters] [run options] --x ... --y ... --out atlas.zarr [--scheduler ADDRESS]   atlas
    hmfreduced figures   [--quick] [--outdir D]                      regenerate the paper's figures (main job)
    hmfreduced derive    [--check]                                    regenerate the SymPy derivations
    hmfreduced ringdown  [parameter options] --from-regime {1a,1b,2} [--ramp T] [--delay T] [--json]
                                                                      the force switched off: full vs reduced vs closed

Parameters (every command that takes a parameter set): ``--case NAME`` (a figure caption of the paper), or
``--N``, ``--K`` | ``--Kbar``, ``--F``, ``--gamma-mean``, ``--gamma-std``, ``--seed`` | ``--gamma-file``,
``--gamma1``. Run options build one :class:`~hmfreduced.options.RunOptions`, which owns their defaults and
checks: ``--transient``, ``--window``, ``--n-sub``, ``--method {dop853,cvode,rk4}``, ``--rtol``,
``--atol``, ``--dt``, ``--cvode-max-order``, ``--t0``, ``--initial``, ``--max-steps``, ``--progress`` |
``--quiet``.

Exit status: 0 done; 2 bad input (one line on stderr, before any work); 3 solver failure (one line with
what to change, in terms of these options); 4 a result computed but not written where asked (the
line says where it was kept); 130 interrupted (Ctrl-C); 141 stdout closed early (``| head``).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import re
import sys
import warnings
from pathlib import Path

import numpy as np

from ._io import (
    OutputError,
    atomic_write,
    atomic_write_text,
    check_memory,
    check_output_path,
    finite_tree,
    format_bytes,
    write_or_keep,
)

__all__ = ["main", "build_parser", "add_param_options", "params_from_args", "run_options_from_args",
           "EXIT_USAGE", "EXIT_SOLVER", "EXIT_OUTPUT", "EXIT_INTERRUPT"]

EXIT_USAGE = 2
EXIT_SOLVER = 3
EXIT_OUTPUT = 4
EXIT_INTERRUPT = 130
EXIT_PIPE = 141          # 128 + SIGPIPE, what a shell reports for a writer whose reader went away

# Parameter defaults of the command line (the Python API has none: Params takes every value).
DEFAULT_N = 100
DEFAULT_GAMMA_MEAN = 0.2
DEFAULT_GAMMA_STD = 0.05
DEFAULT_SEED = 0

# Memory of a run per state value, in float64 vectors: DOP853 keeps 16 stage vectors, 7 dense-output
# vectors and 3 states (CVODE's Adams order 5 needs fewer); the averaging window adds 2 (4N + 1)
# accumulators to the 2N dynamical states (hmfreduced.averaging).
_RUN_VECTORS = 26
# Memory of a trajectory sample in the output: the samples, their copy in the Dataset and the netCDF bytes.
_TRAJECTORY_COPIES = 3
# Closed forms: some tens of per-oscillator float64 arrays (quantities, rates, conditions, JSON lists).
_ANALYTIC_VECTORS = 40
# Sub-windows shorter than one forcing period cannot average the power terms at all (a window of
# 1e-300 returns 0 +- 0); the library warns below 12 periods (options.MIN_PERIODS_PER_SUB).
_MIN_SUB_PERIODS = 1.0
# Input text files larger than this many bytes per expected value are refused before reading.
_TEXT_BYTES_PER_VALUE = 64

# run-option name in the Python API -> command-line flag (advice and errors are printed in CLI terms)
_FLAGS = {"max_steps": "--max-steps", "n_sub": "--n-sub", "cvode_max_order": "--cvode-max-order",
          "rtol": "--rtol", "atol": "--atol", "dt": "--dt", "t0": "--t0", "transient": "--transient",
          "window": "--window", "initial": "--initial", "method": "--method", "checkpoint": "--checkpoint",
          "gamma mean": "--gamma-mean", "gamma std": "--gamma-std", "gamma1": "--gamma1", "seed": "--seed"}
_RUN_FIELDS = ("transient", "window", "n_sub", "method", "rtol", "atol", "dt", "cvode_max_order", "t0",
               "initial", "max_steps", "checkpoint")
_PARAM_DESTS = ("N", "K", "Kbar", "F", "gamma_mean", "gamma_std", "seed", "gamma_file", "gamma1")


class UsageError(ValueError):
    """Bad input detected by the command line itself (already phrased in its terms)."""


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message (no usage dump) and exit status 2."""

    def error(self, message):  # noqa: D401 - argparse API
        self.exit(EXIT_USAGE, f"{self.prog}: error: {' '.join(message.split())}\n")


def cli_terms(message: str) -> str:
    """A library message in the command line's terms: ``max_steps`` -> ``--max-steps``, one line."""
    message = " ".join(str(message).split())
    message = re.sub(r"method '(\w+)'", r"--method \1", message)
    message = re.sub(r"\bt_eval points\b", "trajectory samples (a larger --every)", message)
    message = re.sub(r"(?<![-\w])(rtol/atol)\b", "--rtol/--atol", message)
    for name, flag in _FLAGS.items():
        pattern = rf"(?<![-\w'])({re.escape(name)})(?=( must| is| \(now|/|,| or|$))" if " " not in name else \
            rf"^{re.escape(name)}\b"
        message = re.sub(pattern, flag, message)
    return message


# --------------------------------------------------------------------------- options
def add_param_options(p: argparse.ArgumentParser, required: bool = True) -> None:
    """The parameter-set options shared by every command (see module docstring)."""
    g = p.add_argument_group("parameters (non-dimensional, Eqs. mot1/motn)")
    g.add_argument("--case", help="a named case of the paper's figures (fig2, fig3A, fig3B, fig3C, fig4A, fig4B, "
                   "fig4C); replaces the other parameter options")
    g.add_argument("--N", type=int, help=f"number of oscillators (default {DEFAULT_N})")
    kk = g.add_mutually_exclusive_group()
    kk.add_argument("--K", type=float, help="coupling strength K")
    kk.add_argument("--Kbar", type=float, help="coupling Kbar = (N-1)K/N")
    g.add_argument("--F", type=float, help="force amplitude F on oscillator 1")
    g.add_argument("--gamma-mean", type=float, help=f"mean of the normal damping draw (default {DEFAULT_GAMMA_MEAN})")
    g.add_argument("--gamma-std", type=float, help=f"std of the normal damping draw (default {DEFAULT_GAMMA_STD})")
    gg = g.add_mutually_exclusive_group()
    gg.add_argument("--seed", type=int, help=f"seed of the damping draw (default {DEFAULT_SEED})")
    gg.add_argument("--gamma-file", type=Path, help="file with the N damping coefficients (text or .npy)")
    g.add_argument("--gamma1", type=float, help="set gamma_1 (oscillator 1) to this value")
    p.set_defaults(_params_required=required)


def add_run_options(p: argparse.ArgumentParser, *, checkpoint: bool = False) -> None:
    """Run options; argparse defaults are None so that RunOptions fills in its own defaults."""
    g = p.add_argument_group("integration (defaults: hmfreduced.RunOptions)")
    g.add_argument("--transient", type=float, help="transient length in tau (default 60/min(gamma), >= 50 periods)")
    g.add_argument("--window", type=float, help="averaging window in tau (default n-sub x 32 forcing periods)")
    g.add_argument("--n-sub", type=int, help="sub-windows for the error estimate (default 8)")
    g.add_argument("--method", choices=("dop853", "cvode", "rk4"),
                   help="integrator (default dop853; validate: cvode, the reference; rk4: the paper's fixed step)")
    g.add_argument("--rtol", type=float, help="relative tolerance of dop853/cvode (default 1e-10)")
    g.add_argument("--atol", type=float, help="absolute tolerance of dop853/cvode (default 1e-12)")
    g.add_argument("--dt", type=float, help="fixed step of --method rk4 (default 2 pi/100, the paper's)")
    g.add_argument("--cvode-max-order", type=int, help="maximum Adams order of --method cvode (default 5)")
    g.add_argument("--t0", type=float, help="start time (default: the tau of an --initial state file, else 0)")
    g.add_argument("--initial", help="rest (default), corotating, a state file written by simulate --save-state "
                   "(continues at its tau), or a text/.npy file of 2N values theta, theta'")
    g.add_argument("--max-steps", type=int, help="step limit of dop853/cvode per output interval (default 500000)")
    if checkpoint:
        g.add_argument("--checkpoint", type=Path, help="checkpoint file (.npz) written after every segment; "
                       "rerun the same command to resume")
    q = g.add_mutually_exclusive_group()
    q.add_argument("--progress", action="store_true", default=None,
                   help="report progress on stderr (a bar on a terminal, else one line per segment)")
    q.add_argument("--quiet", action="store_true", default=None, help="no progress report")


def _given(args, names) -> dict:
    return {n: getattr(args, n) for n in names if getattr(args, n, None) is not None}


def _flag(dest: str) -> str:
    return "--" + dest.replace("_", "-")


def _case(args):
    from .validate import CASES

    if args.case not in CASES:
        raise UsageError(f"unknown case {args.case!r}; known: {', '.join(CASES)}")
    return CASES[args.case]


def _params_requested(args) -> bool:
    return getattr(args, "case", None) is not None or bool(_given(args, _PARAM_DESTS))


def params_from_args(args, *, memory_vectors: int = 0):
    """Build a Params from the shared options (or ``--case``); raises ValueError on bad input.

    ``memory_vectors``: float64 vectors of length N the command will hold; refused before the draw if
    they would not fit in memory.
    """
    from .params import Params, draw_gamma

    given = _given(args, _PARAM_DESTS)
    if args.case is not None:
        if given:
            raise UsageError(f"--case {args.case} sets the parameters; drop "
                             f"{', '.join(_flag(k) for k in given)} (or give them all without --case)")
        return _case(args).params()
    missing = [f for f, ok in (("--K or --Kbar", "K" in given or "Kbar" in given), ("--F", "F" in given)) if not ok]
    if missing:
        raise UsageError(f"give --case NAME, or the parameters: missing {' and '.join(missing)}")
    N = args.N if args.N is not None else DEFAULT_N
    if N < 2:
        raise UsageError(f"--N must be >= 2 (oscillator 1 plus a non-empty Omega-set), got {N}")
    if memory_vectors:
        check_memory(8.0 * memory_vectors * N, f"N={N}")
    if args.gamma_file is not None:
        clash = [k for k in ("gamma_mean", "gamma_std") if k in given]
        if clash:
            raise UsageError(f"--gamma-file gives the damping coefficients; drop {', '.join(_flag(k) for k in clash)}")
        gamma = _load_values(args.gamma_file, "gamma", N)
        if gamma.shape[0] != N:
            raise UsageError(f"gamma file {args.gamma_file} holds {gamma.shape[0]} values, need N={N}")
        if args.gamma1 is not None:
            gamma[0] = args.gamma1
    else:
        gamma = draw_gamma(N, args.gamma_mean if args.gamma_mean is not None else DEFAULT_GAMMA_MEAN,
                           args.gamma_std if args.gamma_std is not None else DEFAULT_GAMMA_STD,
                           seed=args.seed if args.seed is not None else DEFAULT_SEED, gamma1=args.gamma1)
    if args.Kbar is not None:
        return Params.from_Kbar(N, args.Kbar, args.F, gamma)
    return Params(N=N, K=args.K, F=args.F, gamma=gamma)


def _load_values(path: Path, what: str, n_expected: int) -> np.ndarray:
    """A one-dimensional float array from a text or .npy file; UsageError (one line) for anything else."""
    path = Path(path)
    if not path.exists():
        raise UsageError(f"{what} file {path} does not exist")
    if not path.is_file():
        raise UsageError(f"{what} file {path} is not a regular file")
    if path.suffix == ".npy":
        try:
            a = np.load(path, mmap_mode="r", allow_pickle=False)
        except Exception as exc:
            raise UsageError(f"cannot read {what} file {path} as .npy: {cli_terms(exc)}") from None
        if not isinstance(a, np.ndarray):
            raise UsageError(f"{what} file {path} does not hold one array")
        if a.dtype.kind not in "iuf" or a.dtype.fields is not None:
            raise UsageError(f"{what} file {path} holds dtype {a.dtype}; need real numbers (float or integer)")
        if a.ndim != 1:
            raise UsageError(f"{what} file {path} holds an array of shape {a.shape}; need one dimension")
        check_memory(8.0 * a.size, f"{what} file {path}")
        return np.array(a, dtype=float)
    size = path.stat().st_size
    if size > _TEXT_BYTES_PER_VALUE * n_expected + 4096:
        raise UsageError(f"{what} file {path} has {format_bytes(size)}, far more than {n_expected} numbers need")
    if size == 0:
        raise UsageError(f"{what} file {path} is empty")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            a = np.loadtxt(path, dtype=float, ndmin=1)
    except UnicodeDecodeError:
        raise UsageError(f"{what} file {path} is not a text file (use .npy for binary arrays)") from None
    except (UserWarning, Exception) as exc:
        text = "it holds no numbers" if "no data" in str(exc) else cli_terms(exc)
        raise UsageError(f"cannot read {what} file {path}: {text}") from None
    if a.ndim != 1:
        raise UsageError(f"{what} file {path} holds a table of shape {a.shape}; need one column or one row")
    return a


def _initial_from_args(args, N: int):
    """'rest', 'corotating', a State (from a state file) or an array of 2N values; None if not given."""
    from .integrate import load_state

    spec = args.initial
    if spec is None or spec in ("rest", "corotating"):
        return spec
    path = Path(spec)
    if path.suffix == ".npz":
        if not path.is_file():
            raise UsageError(f"state file {path} does not exist")
        st = load_state(path)
        if st.theta_final.shape != (N,):
            raise UsageError(f"state file {path} holds N={st.theta_final.shape[0]} oscillators, need N={N}")
        return st
    if not path.exists():
        raise UsageError(f"--initial {spec!r} is neither rest, corotating nor an existing file")
    y0 = _load_values(path, "initial-state", 2 * N)
    if y0.shape != (2 * N,):
        raise UsageError(f"initial-state file {path} holds {y0.shape[0]} values, need 2N={2 * N} (theta, then theta')")
    if not np.all(np.isfinite(y0)):
        raise UsageError(f"initial-state file {path} holds non-finite values")
    return y0


def _progress_spec(args):
    """RunOptions.progress: a tqdm bar on a terminal by default, lines with --progress elsewhere, none with --quiet."""
    if getattr(args, "quiet", None):
        return False
    if sys.stderr.isatty():
        return True
    if getattr(args, "progress", None):
        return lambda line: print(f"hmfreduced {args.command}: {line}", file=sys.stderr, flush=True)
    return False


def run_options_from_args(args, params, *, fields=_RUN_FIELDS) -> tuple[object, dict]:
    """(RunOptions, the fields given on the command line): one options object, its defaults its own."""
    from .options import RunOptions

    given = _given(args, [f for f in fields if f != "initial"])
    method = given.get("method")
    if method == "rk4":
        bad = [k for k in ("rtol", "atol", "max_steps", "cvode_max_order") if k in given]
        if bad:
            raise UsageError(f"--method rk4 takes a fixed step (--dt) and does not use "
                             f"{', '.join(_FLAGS[k] for k in bad)}")
    if "cvode_max_order" in given and method != "cvode":
        raise UsageError("--cvode-max-order applies to --method cvode only")
    if "dt" in given and method != "rk4":
        raise UsageError("--dt is the fixed step of --method rk4; give --method rk4, or drop --dt "
                         "(dop853 and cvode choose their own steps)")
    init = _initial_from_args(args, params.N) if "initial" in fields else None
    if init is not None:
        given["initial"] = init
    try:
        opts = RunOptions(progress=_progress_spec(args), **given)
    except ValueError as exc:
        raise UsageError(cli_terms(exc)) from None
    T, W = opts.resolve(params)
    if W / opts.n_sub < _MIN_SUB_PERIODS * 2 * math.pi:
        raise UsageError(f"sub-windows of {W / opts.n_sub:.3g} tau (--window {W:.6g} / --n-sub {opts.n_sub}) are "
                         f"shorter than one forcing period (2 pi): nothing can be averaged; use a longer --window")
    return opts, given


def _check_run_memory(params, n_samples: int = 0) -> None:
    N = params.N
    n = 2 * N + 2 * (4 * N + 1)
    check_memory(8.0 * _RUN_VECTORS * n, f"a run of N={N} oscillators")
    if n_samples:
        check_memory(8.0 * _TRAJECTORY_COPIES * n_samples * 2 * N,
                     f"a trajectory of {n_samples} samples x {2 * N} values")


def _outputs(*pairs) -> None:
    """Check every output path (flag, path) before the work; outputs must differ from each other."""
    seen = {}
    for flag, path in pairs:
        if path is None:
            continue
        check_output_path(path, flag)
        key = os.path.abspath(path)
        if key in seen:
            raise UsageError(f"{seen[key]} and {flag} name the same file {path}")
        seen[key] = flag


# --------------------------------------------------------------------------- output
def _emit(text: str) -> None:
    """Print ``text`` to stdout; if stdout cannot take it (a full disk, not a closed pipe), keep it in a file."""
    try:
        sys.stdout.write(text + "\n")
        sys.stdout.flush()
    except BrokenPipeError:
        raise
    except OSError as exc:
        raise _stdout_failed(exc, text) from None


def _stdout_failed(exc: OSError, text: str) -> OutputError:
    import tempfile

    for folder in (tempfile.gettempdir(), os.getcwd()):
        alt = Path(folder) / f"hmfreduced-unsaved-stdout-{os.getpid()}.txt"
        try:
            atomic_write_text(alt, text + "\n")
        except OSError:
            continue
        _silence_stdout()
        return OutputError(f"could not write to standard output ({exc.strerror or exc}); the output was kept in {alt}")
    _silence_stdout()
    return OutputError(f"could not write to standard output ({exc.strerror or exc}) nor to a file: the output is lost")


def _silence_stdout() -> None:
    """Point stdout at /dev/null so that the interpreter's final flush does not fail again."""
    with contextlib.suppress(Exception):
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, sys.stdout.fileno())
        os.close(fd)


def _print_json(d) -> None:
    _emit(json.dumps(finite_tree(d), allow_nan=False))


# --------------------------------------------------------------------------- commands
def _cmd_simulate(args) -> int:
    from .full import simulate
    from .integrate import save_state
    from .regimes import classify

    if args.every is not None and args.trajectory is None:
        raise UsageError("--every sets the sampling of --trajectory; give --trajectory FILE.nc too")
    if args.trajectory is not None and args.every is None:
        raise UsageError("--trajectory needs --every DT, the time between samples (in tau)")
    params = params_from_args(args)
    _check_run_memory(params)
    opts, _ = run_options_from_args(args, params)
    _outputs(("--save-state", args.save_state), ("--trajectory", args.trajectory),
             ("--checkpoint", args.checkpoint))
    t_eval = None
    if args.trajectory is not None:
        t_eval = _trajectory_times(opts, params, args.every)
        _check_run_memory(params, t_eval.size)
    run = simulate(params, opts, t_eval=t_eval)
    out = run.to_dict()
    out["regime"] = classify(run).to_dict()
    if args.json:
        _print_json(out)
    else:
        _emit(run.summary() + f"\nregime (numerical): {out['regime']['regime']}  ({out['regime']['reason']})")
    failures = []
    if args.save_state is not None:
        try:
            write_or_keep(args.save_state, lambda path: save_state(run, path), "state")
        except OutputError as exc:
            failures.append(str(exc))
    if args.trajectory is not None:
        data = bytes(run.to_xarray().to_netcdf(engine="h5netcdf"))
        try:
            write_or_keep(args.trajectory, lambda path: atomic_write(path, lambda fh: fh.write(data)), "trajectory")
        except OutputError as exc:
            failures.append(str(exc))
    if failures:
        raise OutputError("; ".join(failures))
    return 0


def _trajectory_times(opts, params, every: float) -> np.ndarray:
    from .integrate import State

    if not (math.isfinite(every) and every > 0):
        raise UsageError(f"--every must be a finite time > 0, got {every:g}")
    T, W = opts.resolve(params)
    init = opts.initial
    t0 = opts.t0 if opts.t0 is not None else (float(init.t_end) if isinstance(init, State) else 0.0)
    span = T + W
    n = int(math.floor(span / every * (1 + 1e-12))) + 1
    nbytes = 8.0 * n * 2 * params.N
    if n > 10**9:
        raise UsageError(f"--every {every:g} over tau {t0:.6g}..{t0 + span:.6g} asks for {n:.3g} samples "
                         f"({format_bytes(nbytes)}); use a larger --every")
    check_memory(_TRAJECTORY_COPIES * nbytes, f"--every {every:g} over tau {t0:.6g}..{t0 + span:.6g} "
                 f"({n} samples x {2 * params.N} values)")
    return np.minimum(t0 + every * np.arange(n), t0 + span)


# Closed forms divide by these parameters (measured: ZeroDivisionError at 0 in _generated): regime 1a by
# k and F (sin eta = Gamma/F, sin(theta_1 - Theta) = <gamma>/k), 1b by F (A ~ 1/F), 2 by Kbar.
_CLOSED_FORM_NEEDS = {"1a": ("K", "F"), "1b": ("F",), "2": ("K",)}


def _check_closed_form_domain(params, regime: str) -> None:
    zero = [name for name in _CLOSED_FORM_NEEDS[regime] if getattr(params, name) == 0]
    if zero:
        raise UsageError(f"the closed forms of regime {regime} are not defined at "
                         f"{' and '.join(f'{z} = 0' for z in zero)} (they divide by "
                         f"{' and '.join(zero)}); regime {regime} needs {' > 0 and '.join(zero)} > 0")


def _cmd_analytic(args) -> int:
    from .harmonic import summary

    params = params_from_args(args, memory_vectors=_ANALYTIC_VECTORS)
    regime = args.regime
    if regime is None:
        if args.case is None:
            raise UsageError("give --regime {1a,1b,2} (or --case NAME, whose regime is the default)")
        regime = _case(args).regime
    _check_closed_form_domain(params, regime)
    s = summary(params, regime, source=args.source)
    if args.json:
        _print_json(s)
        return 0
    lines = [f"regime {regime} closed forms ({args.source}), {params!r}"]
    for key, val in s["quantities"].items():
        if isinstance(val, list):
            v = np.asarray([np.nan if x is None else x for x in val], dtype=float)
            rng = "undefined" if not np.any(np.isfinite(v)) else f"[{np.nanmin(v):.6g}, {np.nanmax(v):.6g}]"
            lines.append(f"  {key:10s} n=2..{params.N}: range {rng}")
        else:
            lines.append(f"  {key:10s} = {'undefined' if val is None else val}")
    for key in ("w_Omega", "w_Gamma", "w_F"):
        w = np.asarray([np.nan if x is None else x for x in s[key]], dtype=float)
        lines.append(f"  {key:10s}: oscillator 1 {w[0]: .6e}; Omega-set mean {np.mean(w[1:]): .6e} "
                     f"range [{np.min(w[1:]): .6e}, {np.max(w[1:]): .6e}]")
    lines.append("  a-priori conditions:")
    for name, c in s["conditions"].items():
        ratio = "nan" if c["ratio"] is None else f"{c['ratio']:.4g}"
        lines.append(f"    {name:20s} {ratio:>10s}  {'holds' if c['holds'] else 'FAILS'}  ({c['meaning']})")
    _emit("\n".join(lines))
    return 0


def _cmd_validate(args) -> int:
    from .validate import validate

    if args.case is not None:
        params = params_from_args(args)
        regime, name = args.regime or _case(args).regime, args.case
    else:
        if not _params_requested(args) or args.regime is None:
            raise UsageError("give --case NAME, or the parameters (--K/--Kbar, --F, ...) and --regime")
        params, regime, name = params_from_args(args), args.regime, "custom"
    _check_run_memory(params)
    _, given = run_options_from_args(args, params)
    _outputs(("--csv", args.csv))
    v = validate(params, regime, name=name, progress=_progress_spec(args), **given)
    if args.json:
        _print_json(v.to_dict())
    else:
        _emit(v.table())
    for msg in v.flagged:
        print(f"hmfreduced validate: warning: {' '.join(str(msg).split())}", file=sys.stderr)
    if args.csv is not None:
        text = v.to_csv()
        write_or_keep(args.csv, lambda path: atomic_write_text(path, text), "CSV table")
    return 0


def _cmd_figures(args) -> int:
    from .pipeline import run_all

    if args.outdir is not None:
        out = Path(args.outdir)
        if out.exists() and not out.is_dir():
            raise UsageError(f"--outdir {out} exists and is not a directory")
        check_output_path(out / "fig1.png", "--outdir")
    out = run_all(quick=args.quick, outdir=args.outdir, check_derivations=not args.no_check)
    _emit("\n".join(str(f) for f in out["files"]) + f"\ntotal wall time: {out['wall_time']:.1f} s")
    return 0


def _cmd_map(args) -> int:
    from .integrate import State
    from .regimes import REGIMES
    from .sweep import parse_axis, regime_map

    base = params_from_args(args)
    _check_run_memory(base)
    x, y = parse_axis(args.x), parse_axis(args.y)
    if x[0] == y[0]:
        raise UsageError(f"--x and --y are both {x[0]}; give two different parameters")
    if args.processes < 1:
        raise UsageError(f"--processes must be >= 1, got {args.processes}")
    n_points = len(x[1]) * len(y[1])
    check_memory(8.0 * 8 * n_points, f"a map of {n_points} points")
    _, given = run_options_from_args(args, base)
    init = given.get("initial")
    if isinstance(init, State):            # the map's options are stored as JSON: plain numbers
        given["initial"] = np.concatenate([init.theta_final, init.dtheta_final]).tolist()
        given.setdefault("t0", float(init.t_end))
    elif isinstance(init, np.ndarray):
        given["initial"] = init.tolist()
    _outputs(("--out", args.out))
    progress = not args.quiet
    m = regime_map(base, x, y, out=args.out, run_options=given, processes=min(args.processes, n_points),
                   progress=progress)
    names = dict(enumerate(REGIMES))
    lines = [f"{m.y_name:>10s} \\ {m.x_name}: " + " ".join(f"{v:9.3g}" for v in m.x)]
    for i, yv in enumerate(m.y):
        lines.append(f"{yv:10.4g}    " + " ".join(f"{names.get(int(c), 'failed'):>9s}" for c in m.code[i]))
    lines.append(f"counts: {m.counts()}; data in {args.out}")
    _emit("\n".join(lines))
    return 0


def _cmd_derive(args) -> int:
    from .derive import run

    return run(check=args.check)


# --------------------------------------------------------------------------- sweep and atlas
def _sweep_atlas_options(args, params, *, state_ok: bool):
    """RunOptions (progress and checkpoint off: the commands report per point) and the initial condition."""
    from .integrate import State

    opts, given = run_options_from_args(args, params, fields=tuple(f for f in _RUN_FIELDS if f != "checkpoint"))
    initial = given.get("initial", "rest")
    if isinstance(initial, State) and not state_ok:
        raise UsageError("the atlas starts every point at tau = 0: give --initial rest, corotating or a text/.npy "
                         "file of 2N values, not a state file")
    return opts.replace(progress=False, initial="rest"), initial


def _cmd_sweep(args) -> int:
    from .sweep import check_axes, hysteresis, parse_axis, report, save_dataset, sweep

    params = params_from_args(args)
    axis, values = parse_axis(args.param)
    check_axes(params, [(axis, values)])
    dirs = tuple(d.strip() for d in args.directions.split(","))
    if not dirs or any(d not in ("up", "down") for d in dirs) or len(set(dirs)) != len(dirs):
        raise ValueError(f"--directions must be up, down, up,down or down,up; got {args.directions!r}")
    opts, initial = _sweep_atlas_options(args, params, state_ok=True)
    _outputs(("--out", args.out), ("--figure", args.figure))

    def say(d, v, rec):
        if args.progress:
            print(f"  {d} {axis}={v:.6g}: {rec['regime']}", file=sys.stderr, flush=True)

    ds = sweep(params, axis, values, directions=dirs, options=opts.replace(initial=initial), progress=say)
    if args.out is not None:
        save_dataset(ds, args.out)
    if args.figure is not None:
        from .atlas import plot_hysteresis
        plot_hysteresis(ds, args.figure)
    if args.json:
        _print_json(hysteresis(ds))
    else:
        print(report(ds))
        if args.out is not None:
            print(f"data in {args.out}")
    return 0


def _cmd_atlas(args) -> int:
    from .atlas import atlas, boundary_markdown, map_table, plot_regime_map, plot_validity_map
    from .sweep import check_axes, parse_axis, save_dataset

    params = params_from_args(args)
    x, y = parse_axis(args.x), parse_axis(args.y)
    check_axes(params, [x, y])
    starts = tuple(s.strip() for s in args.starts.split(","))
    opts, initial = _sweep_atlas_options(args, params, state_ok=False)
    _outputs(("--netcdf", args.netcdf))
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    say = (lambda line: print(line, file=sys.stderr, flush=True)) if args.progress else None
    ds = atlas(params, x, y, out=args.out, starts=starts, sweep_axis=args.sweep_axis, initial=initial, options=opts,
               scheduler=args.scheduler, workers=args.workers, progress=True, on_event=say)
    print(map_table(ds))
    print()
    print(boundary_markdown(ds))
    if args.netcdf is not None:
        save_dataset(ds, args.netcdf)
    if args.figures is not None:
        plot_regime_map(ds, args.figures / "regime_map.png")
        plot_validity_map(ds, args.figures / "validity_map.png", start=starts[0])
    print(f"data in {args.out}" + (f" and {args.netcdf}" if args.netcdf is not None else ""))
    return 0


def _add_sweep_atlas_parsers(sub) -> None:
    s = sub.add_parser("sweep", help="adiabatic sweep along one parameter, up and down (hysteresis)")
    add_param_options(s)
    add_run_options(s)
    s.add_argument("--param", required=True,
                   help="swept parameter NAME=lo:hi:n[:log], NAME in F, K, Kbar, gamma1, gamma_mean, sigma_gamma")
    s.add_argument("--directions", default="up,down",
                   help="up, down or both in order (default up,down: up from --initial, then down from where up ended)")
    s.add_argument("--out", type=Path, help="write the sweep Dataset (.nc netCDF-4 or .zarr)")
    s.add_argument("--figure", type=Path, help="draw the hysteresis figure to this file (.png, .pdf)")
    s.add_argument("--json", action="store_true", help="print the branches, switching points and loops as JSON")
    s.set_defaults(func=_cmd_sweep)

    a = sub.add_parser("atlas", help="regimes and closed-form validity on a grid of two parameters x starts "
                       "(zarr store, resumable, dask.distributed)")
    add_param_options(a)
    add_run_options(a)
    a.add_argument("--x", required=True,
                   help="x axis NAME=lo:hi:n[:log], NAME in F, K, Kbar, gamma1, gamma_mean, sigma_gamma, N")
    a.add_argument("--y", required=True, help="y axis, same form")
    a.add_argument("--out", type=Path, required=True,
                   help="zarr store (rerun with the same arguments to resume; other arguments are refused)")
    a.add_argument("--starts", default="rest,corotating,up,down",
                   help="starts: rest, corotating, given (the --initial file), up, down (sweeps along --sweep-axis "
                   "from --initial); default rest,corotating,up,down")
    a.add_argument("--sweep-axis", choices=("x", "y"), default="x", help="axis of the up/down sweeps (default x)")
    a.add_argument("--scheduler", help="address of a running dask scheduler (default: start a LocalCluster)")
    a.add_argument("--workers", type=int, help="worker processes of the LocalCluster (default: one per core)")
    a.add_argument("--netcdf", type=Path, help="also write the Dataset as one netCDF-4 file")
    a.add_argument("--figures", type=Path, help="draw regime_map.png and validity_map.png into this folder")
    a.set_defaults(func=_cmd_atlas)


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    p = _Parser(prog="hmfreduced", description="Energy exchange in globally coupled mechanical phase oscillators "
                "(Sosa & Zanette, PRE 102, 2020): full model, reduced models, closed forms.")
    p.add_argument("--version", action="version", version=f"hmfreduced {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    s = sub.add_parser("simulate", help="integrate the full model and print the stationary rates")
    add_param_options(s)
    add_run_options(s, checkpoint=True)
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.add_argument("--save-state", type=Path, help="write the end state (tau and the state) to this .npz; "
                   "--initial FILE continues from it")
    s.add_argument("--trajectory", type=Path, help="write theta, theta', R, Theta as netCDF to this file")
    s.add_argument("--every", type=float, help="time between trajectory samples (tau)")
    s.set_defaults(func=_cmd_simulate)

    a = sub.add_parser("analytic", help="closed-form amplitudes, frequencies and rates of one regime")
    add_param_options(a)
    a.add_argument("--regime", choices=("1a", "1b", "2"), help="regime (default with --case: the case's)")
    a.add_argument("--source", choices=("paper", "derived"), default="paper",
                   help="the paper's printed formulas (default) or the consistent derivation")
    a.add_argument("--json", action="store_true", help="print one JSON object")
    a.set_defaults(func=_cmd_analytic)

    v = sub.add_parser("validate", help="full vs reduced vs analytic, term by term, for a paper case or parameters")
    v.add_argument("--regime", choices=("1a", "1b", "2"), help="regime to validate (default: the case's)")
    add_param_options(v, required=False)
    add_run_options(v)
    v.add_argument("--json", action="store_true", help="print one JSON object")
    v.add_argument("--csv", type=Path, help="also write the table as CSV to this file")
    v.set_defaults(func=_cmd_validate)

    f = sub.add_parser("figures", help="regenerate every figure of the paper and the validation summary (main job)")
    f.add_argument("--quick", action="store_true", help="low-cost version (small N, short windows)")
    f.add_argument("--outdir", type=Path, help="where to write the figures (default: figures/)")
    f.add_argument("--no-check", action="store_true", help="skip the check that the derivations are current")
    f.set_defaults(func=_cmd_figures)

    m = sub.add_parser("map", help="numerical regime on a grid of two parameters (resumable)")
    add_param_options(m)
    add_run_options(m)
    m.add_argument("--x", required=True, help="x axis NAME=lo:hi:n[:log], NAME in F, K, Kbar, gamma1, gamma_mean")
    m.add_argument("--y", required=True, help="y axis, same form")
    m.add_argument("--out", type=Path, required=True, help="results .npz (rerun to resume)")
    m.add_argument("--processes", type=int, default=2, help="worker processes (default 2)")
    m.set_defaults(func=_cmd_map)

    d = sub.add_parser("derive", help="regenerate the SymPy derivations (hmfreduced/_generated, derivations/REPORT.md)")
    d.add_argument("--check", action="store_true", help="only check that the checked-in files are current")
    d.set_defaults(func=_cmd_derive)

    _add_sweep_atlas_parsers(sub)
    _add_ringdown_parser(sub)
    return p


# --------------------------------------------------------------------------- ringdown (issue 10)
def _add_ringdown_parser(sub) -> None:
    r = sub.add_parser("ringdown", help="switch the force off in a stationary state: full vs reduced vs closed forms")
    r.add_argument("--from-regime", choices=("1a", "1b", "2"), required=True,
                   help="stationary regime to start from; without --K/--Kbar/--F its paper panel (1a: Fig. 2 at "
                        "Kbar=50, 1b: Fig. 3A, 2: Fig. 4A) at --N oscillators")
    add_param_options(r, required=False)
    r.add_argument("--ramp", type=float, default=0.0, help="switch-off ramp length in tau (default 0: abrupt)")
    r.add_argument("--delay", type=float, default=0.0, help="switch off this long after the stationary run's end")
    r.add_argument("--duration", type=float, help="ring-down length in tau (default: 10 decays of the slowest mode)")
    r.add_argument("--method", choices=("dop853", "cvode", "rk4"), default=None, help="integrator (default dop853)")
    r.add_argument("--rtol", type=float, default=None, help="relative tolerance (default 1e-10)")
    r.add_argument("--atol", type=float, default=None, help="absolute tolerance (default 1e-12)")
    r.add_argument("--json", action="store_true", help="print one JSON object")
    r.set_defaults(func=_cmd_ringdown)


def _cmd_ringdown(args) -> int:
    from dataclasses import replace

    from .ringdown import regime_case, ringdown

    given = _given(args, [d for d in _PARAM_DESTS if d != "N"])
    if args.case is not None or given:
        params, name = params_from_args(args), (args.case or "custom")
    else:
        case = replace(regime_case(args.from_regime), N=args.N if args.N is not None else DEFAULT_N)
        params, name = case.params(), case.name
    solver = {k: getattr(args, k) for k in ("method", "rtol", "atol") if getattr(args, k) is not None}
    c = ringdown(params, args.from_regime, name=name, ramp=args.ramp, delay=args.delay, duration=args.duration,
                 **solver)
    if args.json:
        print(json.dumps(c.to_dict(), allow_nan=False))
    else:
        print(c.table())
    for msg in c.flagged:
        print(f"hmfreduced ringdown: WARNING: {msg}", file=sys.stderr)
    return 0


def _show_warning(command: str):
    def show(message, category, filename, lineno, file=None, line=None):
        with contextlib.suppress(Exception):
            print(f"hmfreduced {command}: warning: {cli_terms(message)}", file=sys.stderr, flush=True)
    return show


def main(argv=None) -> int:
    """Run the command line with ``argv`` (default ``sys.argv[1:]``); return the exit status."""
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:                       # --help, --version, or a usage error (already printed)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else EXIT_USAGE)
    cmd = f"hmfreduced {args.command}"
    with warnings.catch_warnings():
        warnings.simplefilter("default")        # the interpreter's defaults, whatever the caller's filters
        for category in (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning):
            warnings.simplefilter("ignore", category)
        warnings.showwarning = _show_warning(args.command)
        try:
            return int(args.func(args) or 0)
        except KeyboardInterrupt:
            ckpt = getattr(args, "checkpoint", None)
            hint = f"; rerun the same command to resume from {ckpt}" if ckpt is not None else ""
            print(f"{cmd}: interrupted{hint}", file=sys.stderr)
            return EXIT_INTERRUPT
        except BrokenPipeError:
            _silence_stdout()
            return EXIT_PIPE
        except OutputError as exc:
            print(f"{cmd}: error: {' '.join(str(exc).split())}", file=sys.stderr)
            return EXIT_OUTPUT
        except Exception as exc:
            return _report(cmd, exc)


def _report(cmd: str, exc: Exception) -> int:
    from .integrate import SolverError

    if isinstance(exc, SolverError):
        print(f"{cmd}: solver failure: {cli_terms(exc)}", file=sys.stderr)
        return EXIT_SOLVER
    if isinstance(exc, ValueError):
        print(f"{cmd}: error: {cli_terms(exc)}", file=sys.stderr)
        return EXIT_USAGE
    if isinstance(exc, MemoryError):
        print(f"{cmd}: error: not enough memory for this problem size", file=sys.stderr)
        return EXIT_USAGE
    if os.environ.get("HMFREDUCED_DEBUG"):
        raise exc
    print(f"{cmd}: internal error ({type(exc).__name__}: {' '.join(str(exc).split())}); please report it "
          f"(HMFREDUCED_DEBUG=1 shows the traceback)", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())

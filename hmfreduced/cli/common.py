"""What every command shares: the parameter and run options, their parsing into Params and RunOptions, output checks
and printing, and the translation of library messages into the command line's terms.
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

from .._io import OutputError, atomic_write_text, check_output_path, finite_tree, format_bytes, require_memory
from ..cases import CASES
from ..params import Params, draw_gamma
from ..solve.methods import check_memory
from ..solve.options import RunOptions
from ..solve.result import load_state
from ..studies import stability

__all__ = ["UsageError", "cli_terms", "add_param_options", "add_run_options", "params_from_args",
           "run_options_from_args", "check_outputs", "emit", "print_json", "progress_spec", "case_of",
           "warn_invariants", "warn_points_invariants", "add_stability_options", "stability_options",
           "swept_parameter_default",
           "EXIT_USAGE", "EXIT_SOLVER", "EXIT_OUTPUT", "EXIT_INTERRUPT", "EXIT_PIPE"]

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

# Memory of a trajectory sample in the output: the samples, their copy in the Dataset and the netCDF bytes.
TRAJECTORY_COPIES = 3
# Sub-windows shorter than one forcing period cannot average the power terms at all (a window of
# 1e-300 returns 0 +- 0); the library warns below 12 periods (options.MIN_PERIODS_PER_SUB).
_MIN_SUB_PERIODS = 1.0
# Input text files larger than this many bytes per expected value are refused before reading.
_TEXT_BYTES_PER_VALUE = 64
# Numbers per oscillator a design record (hmfreduced design --out F.json) may hold: its rates, baselines and curves.
_RECORD_VALUES_PER_OSCILLATOR = 100

# run-option name in the Python API -> command-line flag (advice and errors are printed in CLI terms)
_FLAGS = {"max_steps": "--max-steps", "n_sub": "--n-sub", "cvode_max_order": "--cvode-max-order",
          "rtol": "--rtol", "atol": "--atol", "dt": "--dt", "t0": "--t0", "transient": "--transient",
          "window": "--window", "initial": "--initial", "method": "--method", "checkpoint": "--checkpoint",
          "gamma mean": "--gamma-mean", "gamma std": "--gamma-std", "gamma1": "--gamma1", "seed": "--seed"}
RUN_FIELDS = ("transient", "window", "n_sub", "method", "rtol", "atol", "dt", "cvode_max_order", "t0",
              "initial", "max_steps", "checkpoint")
PARAM_DESTS = ("N", "K", "Kbar", "F", "gamma_mean", "gamma_std", "seed", "gamma_file", "gamma1")


class UsageError(ValueError):
    """Bad input detected by the command line itself (already phrased in its terms)."""


class Parser(argparse.ArgumentParser):
    """argparse with a one-line error message (no usage dump) and exit status 2."""

    def error(self, message):  # noqa: D401 - argparse API
        self.exit(EXIT_USAGE, f"{self.prog}: error: {' '.join(message.split())}\n")


# Library phrases -> the command line's (applied in order by cli_terms): the user meets options, oscillators counted
# from 1 and plain words, never Python names, zero-based indices or a solver's internal message.
_PHRASES = (
    (r" \(flag -?\d+: [^)]*\)", ""),                         # CVODE's own message (its t, mxstep, tout): the advice says it
    (r" or shorten the output interval", ""),                 # no option sets the solver's output interval
    (r"methods? '(\w+)', '(\w+)' only", r"--method \1 or \2 only"),
    (r"^(N|K|Kbar|F|ramp|delay|duration|starts) must\b", r"--\1 must"),
    (r"start 'given' needs an initial array", "--starts given needs --initial FILE (a text or .npy file of 2N values)"),
    (r" or None, got", ", got"),
    (r"\(window ([^ ]+) / n_sub (\d+)\)", r"(--window \1 / --n-sub \2)"),
    (r"\bgamma\[(\d+)\] = ", lambda m: f"oscillator {int(m.group(1)) + 1} has gamma = "),
    (r"; known: ", "; choose from "),
)


def cli_terms(message: str) -> str:
    """A library message in the command line's terms: ``max_steps`` -> ``--max-steps``, one line.

    Parameters
    ----------
    message : str or Exception

    Returns
    -------
    str
        One line, with the options' flags for their Python names (``n_sub`` -> ``--n-sub``), oscillators counted
        from 1, and no solver-internal detail.

    Examples
    --------
    >>> cli_terms("sub-windows of 1.5 tau (window 3 / n_sub 2) are shorter than one forcing period")
    'sub-windows of 1.5 tau (--window 3 / --n-sub 2) are shorter than one forcing period'
    >>> cli_terms("gamma must be > 0 for every oscillator; gamma[1] = -0.1")
    'gamma must be > 0 for every oscillator; oscillator 2 has gamma = -0.1'
    """
    message = " ".join(str(message).split())
    for pattern, repl in _PHRASES:
        message = re.sub(pattern, repl, message)
    # a list of names to choose from (axes, cases) is what the user types: its names stay as they are
    message, sep, choices = message.partition("; choose from ")
    message = re.sub(r"method '(\w+)'", r"--method \1", message)
    message = re.sub(r"\bt_eval points\b", "trajectory samples (a larger --every)", message)
    message = re.sub(r"(?<![-\w])(rtol/atol)\b", "--rtol/--atol", message)
    for name, flag in _FLAGS.items():
        pattern = rf"(?<![-\w'])({re.escape(name)})(?=( must| is| applies| \(now|/|,| or|$))" if " " not in name else \
            rf"^{re.escape(name)}\b"
        message = re.sub(pattern, flag, message)
    return message + sep + choices


# --------------------------------------------------------------------------- options
def add_param_options(p: argparse.ArgumentParser, required: bool = True) -> None:
    """The parameter-set options shared by every command (see module docstring).

    Parameters
    ----------
    p : argparse.ArgumentParser
    required : bool
        Whether the command needs a parameter set.

    Returns
    -------
    None
    """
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
    gg.add_argument("--gamma-file", type=Path, help="file with the N damping coefficients (text, .npy, or the .json "
                    "record of hmfreduced design --out)")
    g.add_argument("--gamma1", type=float, help="set gamma_1 (oscillator 1) to this value")
    p.set_defaults(_params_required=required)


def add_run_options(p: argparse.ArgumentParser, *, checkpoint: bool = False) -> None:
    """Run options; argparse defaults are None so that RunOptions fills in its own defaults.

    Parameters
    ----------
    p : argparse.ArgumentParser
    checkpoint : bool
        Also offer ``--checkpoint``.

    Returns
    -------
    None
    """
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


def given(args, names) -> dict:
    """The options of ``names`` the user gave (not None)."""
    return {n: getattr(args, n) for n in names if getattr(args, n, None) is not None}


def flag(dest: str) -> str:
    """The command-line flag of an argparse destination (gamma_mean -> --gamma-mean)."""
    return "--" + dest.replace("_", "-")


def case_of(args):
    """The :class:`~hmfreduced.cases.Case` named by ``--case`` (UsageError if unknown).

    Parameters
    ----------
    args : argparse.Namespace

    Returns
    -------
    Case
    """
    if args.case not in CASES:
        raise UsageError(f"unknown case {args.case!r}; choose from {', '.join(CASES)}")
    return CASES[args.case]


def params_requested(args) -> bool:
    """Whether --case or any parameter option was given."""
    return getattr(args, "case", None) is not None or bool(given(args, PARAM_DESTS))


def params_from_args(args, *, memory_vectors: int = 0):
    """Build a Params from the shared options (or ``--case``); raises ValueError on bad input.

    ``memory_vectors``: float64 vectors of length N the command will hold; refused before the draw if
    they would not fit in memory.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of :func:`add_param_options` (``case``, ``N``, ``K``, ``Kbar``, ``F``, ``gamma_mean``,
        ``gamma_std``, ``seed``, ``gamma_file``, ``gamma1``).
    memory_vectors : int
        Number of float64 vectors of length N the command will hold (0: no check).

    Returns
    -------
    Params
        The case's parameters, or those given (N defaults to :data:`DEFAULT_N`; the damping coefficients drawn, or
        read from ``--gamma-file``).
    """
    have = given(args, PARAM_DESTS)
    if args.case is not None:
        if have:
            raise UsageError(f"--case {args.case} sets the parameters; drop "
                             f"{', '.join(flag(k) for k in have)} (or give them all without --case)")
        return case_of(args).params()
    missing = [f for f, ok in (("--K or --Kbar", "K" in have or "Kbar" in have), ("--F", "F" in have)) if not ok]
    if missing:
        raise UsageError(f"give --case NAME, or the parameters: missing {' and '.join(missing)}")
    N = args.N if args.N is not None else DEFAULT_N
    if N < 2:
        raise UsageError(f"--N must be >= 2 (oscillator 1 plus a non-empty Omega-set), got {N}")
    if memory_vectors:
        require_memory(8.0 * memory_vectors * N, f"N={N}")
    if args.gamma_file is not None:
        clash = [k for k in ("gamma_mean", "gamma_std") if k in have]
        if clash:
            raise UsageError(f"--gamma-file gives the damping coefficients; drop {', '.join(flag(k) for k in clash)}")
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
            raise UsageError(f"cannot read {what} file {path}: {_npy_reason(exc)}") from None
        if not isinstance(a, np.ndarray):
            raise UsageError(f"{what} file {path} does not hold one array")
        if a.dtype.kind not in "iuf" or a.dtype.fields is not None:
            raise UsageError(f"{what} file {path} holds dtype {a.dtype}; need real numbers (float or integer)")
        if a.ndim != 1:
            raise UsageError(f"{what} file {path} holds an array of shape {a.shape}; need one dimension")
        require_memory(8.0 * a.size, f"{what} file {path}")
        return np.array(a, dtype=float)
    if path.suffix == ".json" and what == "gamma":
        return _load_design_record(path, n_expected)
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
        raise UsageError(f"cannot read {what} file {path}: {_text_reason(exc)}") from None
    if a.ndim != 1:
        raise UsageError(f"{what} file {path} holds a table of shape {a.shape}; need one column or one row")
    return a


def _npy_reason(exc: Exception) -> str:
    """Why numpy could not read a .npy file, in plain words (not its format versions or memory-mapping)."""
    text = str(exc)
    if "No data left" in text or isinstance(exc, EOFError):
        return "it is empty or truncated"
    if "Python objects" in text or "allow_pickle" in text:
        return "it holds Python objects; need an array of real numbers"
    return "it is not a valid .npy file"


def _text_reason(exc: Exception) -> str:
    """Why numpy.loadtxt could not read a text file of numbers, in plain words (rows counted from 1)."""
    text = " ".join(str(exc).split())
    if "no data" in text.lower():
        return "it holds no numbers"
    m = re.search(r"could not convert string (.+) to \w+ at row (\d+), column (\d+)", text)
    if m:          # numpy counts these rows from 0 and the columns from 1
        return f"{m.group(1)} (data row {int(m.group(2)) + 1}, column {m.group(3)}) is not a number"
    m = re.search(r"number of columns changed from (\d+) to (\d+) at row (\d+)", text)
    if m:          # and these rows from 1
        return (f"data row {m.group(3)} holds {m.group(2)} value(s), the rows before it {m.group(1)}: need one column "
                "or one row of numbers")
    return cli_terms(text)


def _load_design_record(path: Path, n_expected: int) -> np.ndarray:
    """The damping vector of a ``hmfreduced design --out F.json`` record (its "gamma"), or a JSON list of numbers."""
    # a design record holds some tens of numbers per oscillator (rates, curves, baselines) besides the dampings
    if path.stat().st_size > _RECORD_VALUES_PER_OSCILLATOR * _TEXT_BYTES_PER_VALUE * max(n_expected, 200) + 4096:
        raise UsageError(f"gamma file {path} has {format_bytes(path.stat().st_size)}, far more than a design record "
                         f"of {n_expected} oscillators")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise UsageError(f"cannot read gamma file {path} as JSON: {' '.join(str(exc).split())}") from None
    g = data.get("gamma") if isinstance(data, dict) else data
    if not isinstance(g, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in g):
        raise UsageError(f"gamma file {path}: need a JSON list of numbers or an object with one under 'gamma' "
                         f"(the record of hmfreduced design --out)")
    return np.array(g, dtype=float)


def _initial_from_args(args, N: int):
    """'rest', 'corotating', a State (from a state file) or an array of 2N values; None if not given."""
    spec = args.initial
    if spec is None or spec in ("rest", "corotating"):
        return spec
    if not spec.strip():
        raise UsageError("--initial is empty: give rest, corotating, a state file or a text/.npy file of 2N values")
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


def progress_spec(args):
    """RunOptions.progress: a tqdm bar on a terminal by default, lines with --progress elsewhere, none with --quiet.

    Parameters
    ----------
    args : argparse.Namespace

    Returns
    -------
    bool or callable
    """
    if getattr(args, "quiet", None):
        return False
    if sys.stderr.isatty():
        return True
    if getattr(args, "progress", None):
        return lambda line: print(f"hmfreduced {args.command}: {line}", file=sys.stderr, flush=True)
    return False


def run_options_from_args(args, params, *, fields=RUN_FIELDS) -> tuple[object, dict]:
    """(RunOptions, the fields given on the command line): one options object, its defaults and its method rules
    its own (``RunOptions`` refuses an option the method does not take; the message is put in the flags' terms).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of :func:`add_run_options`.
    params : Params
        The parameters of the run (N for an ``--initial`` file; the resolved transient and window).
    fields : tuple of str
        The RunOptions fields to take from ``args`` (default :data:`RUN_FIELDS`).

    Returns
    -------
    opts : RunOptions
        The options (with the progress display of :func:`progress_spec`).
    given : dict
        The fields given on the command line, by name (``initial`` as 'rest', 'corotating', a State or an array of
        2N values).
    """
    given_ = given(args, [f for f in fields if f != "initial"])
    init = _initial_from_args(args, params.N) if "initial" in fields else None
    if init is not None:
        given_["initial"] = init
    try:
        opts = RunOptions(progress=progress_spec(args), **given_)
    except ValueError as exc:
        raise UsageError(cli_terms(exc)) from None
    T, W = opts.resolve(params)
    if W / opts.n_sub < _MIN_SUB_PERIODS * 2 * math.pi:
        raise UsageError(f"sub-windows of {W / opts.n_sub:.3g} tau (--window {W:.6g} / --n-sub {opts.n_sub}) are "
                         f"shorter than one forcing period (2 pi): nothing can be averaged; use a longer --window")
    return opts, given_


def check_run_memory(params, options: RunOptions | None = None, n_samples: int = 0) -> None:
    """Refuse a run (and a trajectory of ``n_samples``) that would not fit, before any work (one estimate:
    :func:`hmfreduced.solve.methods.check_memory`)."""
    o = options or RunOptions()
    check_memory(params.N, o.method, n_sub=o.n_sub, n_t=n_samples)
    if n_samples:
        require_memory(8.0 * TRAJECTORY_COPIES * n_samples * 2 * params.N,
                       f"a trajectory of {n_samples} samples x {2 * params.N} values")


def check_outputs(*pairs) -> None:
    """Check every output path (flag, path) before the work; outputs must differ from each other.

    Parameters
    ----------
    *pairs : (str, path or None)
        The flag and its path (None: not asked for).

    Returns
    -------
    None
        UsageError (one line) for a path that cannot be written or named twice.
    """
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
def emit(text: str) -> None:
    """Print ``text`` to stdout; if stdout cannot take it (a full disk, not a closed pipe), keep it in a file.

    Parameters
    ----------
    text : str

    Returns
    -------
    None
        OutputError naming the file kept when stdout failed.
    """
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
        silence_stdout()
        return OutputError(f"could not write to standard output ({exc.strerror or exc}); the output was kept in {alt}")
    silence_stdout()
    return OutputError(f"could not write to standard output ({exc.strerror or exc}) nor to a file: the output is lost")


def silence_stdout() -> None:
    """Point stdout at /dev/null so that the interpreter's final flush does not fail again."""
    with contextlib.suppress(Exception):
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, sys.stdout.fileno())
        os.close(fd)


def print_json(d) -> None:
    """Print ``d`` as one JSON object (NaN and inf as null), through :func:`emit`.

    Parameters
    ----------
    d : dict

    Returns
    -------
    None
    """
    emit(json.dumps(finite_tree(d), allow_nan=False))


def warn_invariants(run) -> None:
    """One warning line when a run's invariants fail beyond their error bars (:attr:`Run.invariants`).

    Parameters
    ----------
    run : Run
        The result of a run.

    Returns
    -------
    None
    """
    inv = run.invariants
    if not inv["ok"]:
        warnings.warn(f"the invariants fail beyond their error bars (balance {inv['balance_excess']:.3g}, sum rule "
                      f"{inv['sum_rule_excess']:.3g} times its bar): the rates are not to be trusted; tighten --rtol/"
                      f"--atol (or a smaller --dt) and rerun", stacklevel=2)


def warn_points_invariants(ds) -> None:
    """One warning line when points of a sweep or atlas Dataset are flagged (``invariants_ok`` 0).

    Parameters
    ----------
    ds : xarray.Dataset
        A sweep's or an atlas's Dataset (:mod:`hmfreduced.studies.record`).

    Returns
    -------
    None
    """
    flagged = np.asarray(ds["invariants_ok"].values) == 0
    if flagged.any():
        warnings.warn(f"{int(flagged.sum())} of {flagged.size} points have invariants that fail beyond their error "
                      f"bars (variable 'invariants_ok' = 0): their rates are not to be trusted", stacklevel=2)


def add_stability_options(s) -> None:
    """The options of the leading Lyapunov exponents (:mod:`hmfreduced.studies.stability`): ``--stability``,
    ``--exponents``, ``--reorth-interval``, ``--exact-exponents``.

    Parameters
    ----------
    s : argparse.ArgumentParser
        A command's parser (simulate: beside its run; sweep: at each point).
    """
    g = s.add_argument_group("stability (Lyapunov exponents beside the run)")
    g.add_argument("--stability", action="store_true", help="also the leading Lyapunov exponents of the state, with "
                   "error bars and a verdict (stable point, torus, chaotic)")
    g.add_argument("--exponents", type=int, help=f"number of exponents of --stability, 1..2N (default "
                   f"{stability.DEFAULT_K})")
    g.add_argument("--reorth-interval", type=float, help="mean re-orthonormalisation interval of --stability in tau "
                   "(default 8 pi, four forcing periods)")
    g.add_argument("--exact-exponents", choices=stability.EXACT_CHOICES, help="'auto' (default): --stability gives "
                   f"a state locked to the force (regime 1a, N <= {stability.EXACT_MAX_N}) its exact exponents and "
                   "integrates tangent vectors for any other; 'never': tangent vectors always")


# library names of the stability options -> their flags (errors are printed in the command line's terms)
_STABILITY_FLAGS = {"k (number of Lyapunov exponents)": "--exponents",
                    "interval (re-orthonormalisation)": "--reorth-interval"}


def stability_options(args, params, opts):
    """The :class:`~hmfreduced.studies.stability.StabilityOptions` of ``--stability`` (None without it), checked
    against the run before any work; UsageError (one line, in the flags' terms) for bad values.

    Parameters
    ----------
    args : argparse.Namespace
        With the options of :func:`add_stability_options`.
    params : Params
    opts : RunOptions

    Returns
    -------
    StabilityOptions or None
    """
    if not args.stability:
        for flag, value in (("--exponents", args.exponents), ("--reorth-interval", args.reorth_interval),
                            ("--exact-exponents", args.exact_exponents)):
            if value is not None:
                raise UsageError(f"{flag} is an option of --stability; give --stability too")
        return None
    kw = {"k": args.exponents, "interval": args.reorth_interval, "exact": args.exact_exponents}
    try:
        st = stability.StabilityOptions(**{k: v for k, v in kw.items() if v is not None})
        st.check(params.N, opts.method)
    except ValueError as exc:
        msg = str(exc)
        for name, flag in _STABILITY_FLAGS.items():
            msg = msg.replace(name, flag)
        raise UsageError(msg) from None
    return st


def swept_parameter_default(args, name: str, value: float) -> None:
    """A swept or continued F, K or Kbar stands for the option of the same name when that was not given.

    ``sweep --param F=...`` and ``branches --param F=...`` need no ``--F`` of their own: the parameter is set point
    by point; ``value`` (the first of its values) completes the base parameters.

    Parameters
    ----------
    args : argparse.Namespace
        With the options of :func:`add_param_options` (changed in place).
    name : str
        The swept parameter.
    value : float
    """
    if args.case is None and name in ("F", "K", "Kbar") and getattr(args, name) is None and \
            (name == "F" or (args.K is None and args.Kbar is None)):
        setattr(args, name, float(value))

"""ns per element of sin + cos: libm (through numba and numpy) against hmfreduced.model.sincos, alone and in context.

    .venv/bin/python bench/sincos_bench.py                   # ~1 min; writes bench/results-sincos.json
    .venv/bin/python bench/sincos_bench.py --prefer-512      # the same with LLVM allowed 512-bit vectors

Element-wise, on float64 arrays x -> (sin x, cos x) of 1e3, 1e5 and 1e6 elements:

* ``numba-libm``: a numba loop calling np.sin and np.cos (LLVM merges them into one libm sincos call);
* ``numpy``: the ufuncs, np.sin(x, out=s) and np.cos(x, out=c);
* ``sincos_array``: hmfreduced.model.sincos's vectorised loop.

In context, the mean field of Eq. (3) (Z) as the kernels compute it (hmfreduced/model/kernels.py
``mean_field``: blocks of MEAN_FIELD_BLOCK oscillators, each filling sn, cn and returning its sums):

* ``block-libm``: the kernels' block as it was before they used sincos (np.sin, np.cos in one loop with the sums);
* ``block-sincos``: a copy of it calling ``sincos`` in the same single loop. The running sums are an
  ordered floating-point reduction, which LLVM does not vectorise without fast-math, so this loop
  stays scalar (the gain is then branch-free code instead of libm's calls);
* ``block-sincos-split``: the same block in two passes, ``sincos_array`` on the block's slices
  (vectorised), then the sums in index order; bitwise the same sums as ``block-sincos``. This is what the
  kernels do now (``kernels._sincos_block``).

Arguments: uniform in [-pi, pi] (libm's fastest path) and in [0, 1e6] (the unwrapped phases of a long
run). Each sample times enough calls for ~2 ms (at least one); the variants are interleaved within each
of ``--reps`` rounds and the table shows the median and the minimum over the rounds. Calls are made from
Python, so the 1e3 rows include ~0.2-0.5 ns per element of dispatch.

``--prefer-512`` sets NUMBA_CPU_FEATURES to the host's features minus ``prefer-256-bit`` (LLVM's tuning
for AVX-512 CPUs keeps 256-bit vectors unless told otherwise) and a temporary numba cache, before
numba is imported; the results are bitwise the same (tests/test_sincos.py), only the speed changes.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

if "--prefer-512" in sys.argv:
    import llvmlite.binding as _ll

    os.environ["NUMBA_CPU_FEATURES"] = _ll.get_host_cpu_features().flatten() + ",-prefer-256-bit"
    os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="sincos-bench-numba-")

import numba  # noqa: E402
import numpy as np  # noqa: E402

from hmfreduced.model.parallel import MEAN_FIELD_BLOCK  # noqa: E402
from hmfreduced.model.sincos import sincos, sincos_array  # noqa: E402

#: seconds per timing sample: far above the timer's resolution, short enough that most samples
#: escape the other processes' time slices on a shared machine (the median then reads the quiet cost)
SAMPLE_SECONDS = 0.002
#: relative agreement of the mean field computed with libm and with sincos (each term within ~1 ulp)
CONTEXT_RTOL = 1e-12


@numba.njit(cache=True)
def numba_libm(x, s, c):
    for i in range(x.shape[0]):
        s[i] = np.sin(x[i])
        c[i] = np.cos(x[i])


def numpy_ufuncs(x, s, c):
    np.sin(x, out=s)
    np.cos(x, out=c)


@numba.njit(cache=True)
def _block_libm(theta, sn, cn, lo, hi):
    """The kernels' block before they used sincos: libm's sin and cos and the sums in one loop."""
    c = 0.0
    s = 0.0
    for n in range(lo, hi):
        sn[n] = np.sin(theta[n])
        cn[n] = np.cos(theta[n])
        c += cn[n]
        s += sn[n]
    return c, s


@numba.njit(cache=True)
def _block_sincos(theta, sn, cn, lo, hi):
    """_block_libm with sincos: the same loop, the same order of the sums."""
    c = 0.0
    s = 0.0
    for n in range(lo, hi):
        sn[n], cn[n] = sincos(theta[n])
        c += cn[n]
        s += sn[n]
    return c, s


@numba.njit(cache=True)
def _block_sincos_split(theta, sn, cn, lo, hi):
    """_block_sincos as two passes: sincos_array on the block's slices (vectorised), then the ordered
    sums (serial). Slices, not ``for n in range(lo, hi)``: numba keeps its negative-index wraparound
    select on sn[n] when n's sign is unknown, and that loop, though vectorised, took 4.2 against
    2.6 ns per element here (4096 elements in cache)."""
    sincos_array(theta[lo:hi], sn[lo:hi], cn[lo:hi])
    c = 0.0
    s = 0.0
    for n in range(lo, hi):
        c += cn[n]
        s += sn[n]
    return c, s


def _mean_field_with(block):
    """kernels.mean_field's loop over blocks (oscillator 1 aside), with the given block function."""

    @numba.njit(cache=False)
    def mean_field(theta, sn, cn):
        N = theta.shape[0]
        sn[0] = np.sin(theta[0])
        cn[0] = np.cos(theta[0])
        nb = (N - 1 + MEAN_FIELD_BLOCK - 1) // MEAN_FIELD_BLOCK
        C = 0.0
        S = 0.0
        for b in range(nb):
            c, s = block(theta, sn, cn, 1 + b * MEAN_FIELD_BLOCK, min(N, 1 + (b + 1) * MEAN_FIELD_BLOCK))
            C += c
            S += s
        return C / (N - 1), S / (N - 1)

    return mean_field


VARIANTS = {
    "numba-libm": numba_libm,
    "numpy": numpy_ufuncs,
    "sincos_array": sincos_array,
    "block-libm": _mean_field_with(_block_libm),
    "block-sincos": _mean_field_with(_block_sincos),
    "block-sincos-split": _mean_field_with(_block_sincos_split),
}


def _sample(f, args, inner):
    t0 = time.perf_counter()
    for _ in range(inner):
        f(*args)
    return (time.perf_counter() - t0) / inner


def _check_context(x):
    """The in-context variants agree: the two sincos blocks bitwise, libm's within CONTEXT_RTOL."""
    out = {}
    for name in ("block-libm", "block-sincos", "block-sincos-split"):
        sn, cn = np.empty_like(x), np.empty_like(x)
        out[name] = (VARIANTS[name](x, sn, cn), sn.copy(), cn.copy())
    (ref, _, _), (ours, sn1, cn1), (split, sn2, cn2) = out.values()
    if ours != split or not (np.array_equal(sn1, sn2) and np.array_equal(cn1, cn2)):
        raise AssertionError("block-sincos and block-sincos-split differ")
    scale = np.hypot(*ref) + 1.0 / np.sqrt(x.size)
    dev = max(abs(a - b) for a, b in zip(ref, ours, strict=True)) / scale
    if dev > CONTEXT_RTOL:
        raise AssertionError(f"mean field with sincos differs from libm's by {dev:.2e} (relative)")
    return dev


def run(sizes, reps, seed=1):
    rng = np.random.default_rng(seed)
    rows = []
    for label, lo, hi in (("[-pi, pi]", -np.pi, np.pi), ("[0, 1e6]", 0.0, 1e6)):
        for n in sizes:
            x = rng.uniform(lo, hi, n)
            s, c = np.empty_like(x), np.empty_like(x)
            dev = _check_context(x)
            inner = {}
            for name, f in VARIANTS.items():
                f(x, s, c)                                   # compile or load, and warm the caches
                t = _sample(f, (x, s, c), 1)
                inner[name] = max(1, int(SAMPLE_SECONDS / max(t, 1e-9)))
            times = {name: [] for name in VARIANTS}
            for _ in range(reps):
                for name, f in VARIANTS.items():
                    times[name].append(_sample(f, (x, s, c), inner[name]) / n * 1e9)
            for name, ts in times.items():
                rows.append({"range": label, "n": n, "variant": name, "ns_per_element": float(np.median(ts)),
                             "min": float(min(ts)), "max": float(max(ts)), "calls_per_sample": inner[name],
                             "context_deviation": dev if name.startswith("block") else None})
    return rows


def _table(rows):
    lines = ["| range | n | variant | ns/element (median) | min | median vs numba-libm or block-libm |",
             "|---|---:|---|---:|---:|---:|"]
    base = {}
    for r in rows:
        if r["variant"] in ("numba-libm", "block-libm"):
            base[(r["range"], r["n"], r["variant"].split("-")[0])] = r["ns_per_element"]
    for r in rows:
        fam = "block" if r["variant"].startswith("block") else "numba"
        b = base[(r["range"], r["n"], fam)]
        lines.append(f"| {r['range']} | {r['n']:.0e} | `{r['variant']}` | {r['ns_per_element']:.2f} | "
                     f"{r['min']:.2f} | {b / r['ns_per_element']:.1f}x |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=float, nargs="+", default=[1e3, 1e5, 1e6])
    ap.add_argument("--reps", type=int, default=41, help="interleaved rounds (median over them)")
    ap.add_argument("--prefer-512", action="store_true", help="let LLVM use 512-bit vectors (see the docstring)")
    ap.add_argument("--out", type=Path, default=None, help="JSON output (default bench/results-sincos[-512].json)")
    args = ap.parse_args(argv)
    out = args.out or ROOT / "bench" / ("results-sincos-512.json" if args.prefer_512 else "results-sincos.json")
    t0 = time.perf_counter()
    rows = run([int(n) for n in args.sizes], args.reps)
    wall = time.perf_counter() - t0
    table = _table(rows)
    print(table)
    print(f"({wall:.0f} s; mean field with sincos vs libm: max relative deviation "
          f"{max(r['context_deviation'] or 0 for r in rows):.1e})")
    import llvmlite.binding as ll

    cpu = next((ln.split(":", 1)[1].strip() for ln in Path("/proc/cpuinfo").read_text().splitlines()
                if ln.startswith("model name")), platform.processor())
    meta = {"cpu": cpu, "llvm_cpu": ll.get_host_cpu_name(), "cores": os.cpu_count(),
            "numba": numba.__version__, "numpy": np.__version__, "prefer_512": args.prefer_512,
            "reps": args.reps, "sample_seconds": SAMPLE_SECONDS, "wall_seconds": wall,
            "load_average": os.getloadavg(), "date": time.strftime("%Y-%m-%d %H:%M")}
    out.write_text(json.dumps({"meta": meta, "rows": rows, "table": table}, indent=1) + "\n")
    print(f"wrote {out.relative_to(ROOT) if out.is_relative_to(ROOT) else out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

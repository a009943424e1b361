"""Repeat one hmfreduced CVODE run (or the same run of bench/native_cvode.c) for a sampling profiler.

Used for the profile in bench/README.md ("Where the time goes")::

    perf record -o /tmp/hmf.data -F 1000 .venv/bin/python bench/profile_cvode.py hmf
    perf record -o /tmp/c.data   -F 1000 .venv/bin/python bench/profile_cvode.py native
    perf report -i /tmp/hmf.data --no-children --sort dso --stdio

The problem is bench.py's regime 1b at N = 100 with the full-run spans (40 periods of dynamics,
then 4 sub-windows of 16 periods), rtol 1e-8, atol 1e-10. With ``--repeat 40`` the set-up (imports,
the warm state, compilation) is a few per cent of the samples.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench as B  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("which", choices=["hmf", "native"])
    ap.add_argument("--regime", default="1b", choices=["1b", "2"])
    ap.add_argument("--N", type=int, default=100)
    ap.add_argument("--rtol", type=float, default=1e-8)
    ap.add_argument("--repeat", type=int, default=40)
    args = ap.parse_args(argv)
    params = B.make_case(args.regime, args.N)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        y0 = B.warm_state(params)
    spans = (40 * B.TWO_PI, 4 * 16 * B.TWO_PI, 4)
    if args.which == "hmf":
        B.run_hmf(params, y0, spans, "cvode", args.rtol)
        c = time.perf_counter()
        for _ in range(args.repeat):
            B.run_hmf(params, y0, spans, "cvode", args.rtol)
    else:
        exe = B.build_native()
        with tempfile.NamedTemporaryFile("w", suffix=".txt", delete=False) as fh:
            fh.write(B.native_input(params, y0, spans, args.rtol))
        c = time.perf_counter()
        for _ in range(args.repeat):
            subprocess.run([str(exe), fh.name], check=True, capture_output=True)
        Path(fh.name).unlink()
    print(f"{args.which}: {(time.perf_counter() - c) / args.repeat:.4f} s per run", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

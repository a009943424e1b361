"""The compiled code's one way of running a loop on numba's threads: blocks handed out dynamically.

Every threaded loop of the package (the mean field and the right-hand side of the full model, the element-wise
loops of a DOP853 step) is cut into fixed blocks of :data:`BLOCK` components (the mean field's sums into blocks of
:data:`MEAN_FIELD_BLOCK` oscillators), and its blocks are handed out dynamically: :data:`LANES` lanes (iterations
of a ``prange``, at least one per thread) each take the next block from a shared counter, incremented atomically
(:func:`fetch_add`), until none is left. numba's own ``prange`` schedules statically (equal contiguous shares decided
before the loop); on shared cores one thread is often slower (its vCPU descheduled), and the other then waits at
the loop's end (N = 1e5: 1.4-1.8x on 2 threads statically, 1.79x dynamically; bench/README.md).

Which thread computes a block never changes what is computed, and every reduction is stored per block and summed
in block order afterwards, so threaded results are bitwise the serial ones. The drivers themselves (one per loop
body) are generated from one template (``tools/compiled_drivers.py`` writes ``model/_threaded.py`` and
``solve/_threaded.py``): numba cannot take the body as an argument of a parallel function and still cache it on
disk (a dispatcher argument is typed by its identity, which differs in every process).
"""

from __future__ import annotations

import numba
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["BLOCK", "MEAN_FIELD_BLOCK", "LANES", "fetch_add", "lanes", "n_blocks", "block_bounds"]

#: Components per block of the element-wise threaded loops.
BLOCK = 8192
#: Oscillators per block of the mean-field sums. 4096 values of sin and cos (64 KB) fit in L2; at N = 1e6 this
#: gives 245 blocks, enough to balance any thread count.
MEAN_FIELD_BLOCK = 4096
#: prange iterations of a dynamically scheduled loop (>= any thread count used here)
LANES = 64


@intrinsic
def fetch_add(typingctx, counter, index):
    """Atomically ``old = counter[index]; counter[index] += 1; return old`` (compiled code only).

    Parameters
    ----------
    counter : int64 array
    index : int

    Returns
    -------
    int64
        The value before the increment.
    """
    if not (isinstance(counter, types.Array) and counter.dtype == types.int64 and isinstance(index, types.Integer)):
        return None

    def codegen(context, builder, signature, args):
        aryty, idxty = signature.args
        ary, idx = args
        a = context.make_array(aryty)(context, builder, ary)
        idx = context.cast(builder, idx, idxty, types.intp)
        ptr = cgutils.get_item_pointer(context, builder, aryty, a, [idx])
        return builder.atomic_rmw("add", ptr, context.get_constant(types.int64, 1), "monotonic")

    return types.int64(counter, index), codegen


@numba.njit(cache=True)
def lanes(nb):
    """Lanes of a dynamically scheduled loop over nb blocks.

    Parameters
    ----------
    nb : int

    Returns
    -------
    int
        min(nb, :data:`LANES`).
    """
    return min(nb, LANES)


@numba.njit(cache=True)
def n_blocks(n, block):
    """Number of blocks of ``block`` components that cover n components.

    Parameters
    ----------
    n, block : int

    Returns
    -------
    int
    """
    return (n + block - 1) // block


@numba.njit(cache=True)
def block_bounds(b, block, offset, end):
    """[lo, hi) of block b of ``block`` components, counted from ``offset`` and cut at ``end``.

    Parameters
    ----------
    b, block, offset, end : int

    Returns
    -------
    lo, hi : int
    """
    lo = offset + b * block
    return lo, min(end, lo + block)

"""Running a one-step CasADi function over a long horizon: cached pieces, numeric buffers.

Building a ``mapaccum`` over a whole horizon costs about as much as evaluating it
(~60 us per step), so a horizon is chained from cached ``mapaccum`` pieces of
:data:`CHUNK`, CHUNK/2, ..., 1 steps, and each piece is called through CasADi's numeric
buffers straight into preallocated NumPy arrays (no DM copies). The open-loop
simulation (:mod:`hydraulics.simulate`) and the closed-loop driver
(:mod:`controllers.loop`) both run their horizons here.
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np

CHUNK = 1024
"""Longest horizon piece of one ``mapaccum`` call (pieces are powers of two)."""


def pieces(n: int) -> list[int]:
    """``n`` as a sum of :data:`CHUNK` s and distinct smaller powers of two, longest first."""
    out = [CHUNK] * (n // CHUNK)
    r = n % CHUNK
    bit = CHUNK >> 1
    while r:
        if r & bit:
            out.append(bit)
            r -= bit
        bit >>= 1
    return out


def call(fun: ca.Function, args, results) -> None:
    """Evaluate ``fun`` numerically into preallocated float64 arrays (no DM copies).

    ``args`` and ``results`` are contiguous float64 NumPy arrays laid out as CasADi's
    column-major inputs and outputs (an (n, k) C-order array is a k x n CasADi matrix).
    """
    buf, trigger = fun.buffer()
    for i, a in enumerate(args):
        buf.set_arg(i, memoryview(a))
    for i, r in enumerate(results):
        buf.set_res(i, memoryview(r))
    trigger()


def piece_function(fun: ca.Function, n: int, *, n_carry: int, constants: tuple = (),
                   name: str = "horizon") -> ca.Function:
    """``fun.mapaccum`` over n steps, with the ``constants`` inputs given once.

    The first ``n_carry`` inputs and outputs of ``fun`` are the carried state (input:
    one column, the start; output: n columns, the value after each step); the inputs
    listed in ``constants`` (indices) are the same for every step and take one column;
    the others take one column per step.
    """
    acc = fun.mapaccum(f"{name}_acc_{n}", int(n), int(n_carry))
    if not constants:
        return acc
    args = [ca.MX.sym(fun.name_in(i), fun.size1_in(i),
                      1 if (i < n_carry or i in constants) else int(n))
            for i in range(fun.n_in())]
    return ca.Function(f"{name}_{n}", args, acc(*args),
                       [fun.name_in(i) for i in range(fun.n_in())],
                       [fun.name_out(i) for i in range(fun.n_out())])


def run_horizon(*, n: int, carry0, sequences, constants=(), piece: Callable[[int], ca.Function],
                n_out: tuple[int, ...], after_piece: Callable[[int, int, list], None] | None = None):
    """Run a one-step function over ``n`` steps from cached pieces.

    Parameters
    ----------
    n : int
        Number of steps.
    carry0 : sequence of ndarray
        Start values of the carried inputs.
    sequences : sequence of ndarray
        Per-step inputs, each shaped (n,) or (n, k).
    constants : sequence of ndarray
        Inputs that are the same for every step.
    piece : callable
        ``piece(m)`` returns the (cached) piece function of m steps
        (:func:`piece_function`), inputs ordered carry, sequences, constants.
    n_out : tuple of int
        Rows of each output of the one-step function.
    after_piece : callable, optional
        ``after_piece(i0, m, results)`` after each piece (steps i0..i0+m-1), e.g. to
        stop at the first failure by raising.

    Returns
    -------
    list of ndarray
        Each output shaped (n, rows): the value after every step.
    """
    c = np.ascontiguousarray
    seq = [c(s, dtype=float) for s in sequences]
    const = [c(s, dtype=float) for s in constants]
    results = [np.empty((n, k)) for k in n_out]
    carry = [c(x, dtype=float) for x in carry0]
    nc = len(carry)
    i0 = 0
    for m in pieces(n):
        sl = slice(i0, i0 + m)
        call(piece(m), [*carry, *[s[sl] for s in seq], *const], [r[sl] for r in results])
        if after_piece is not None:
            after_piece(i0, m, results)
        carry = [results[j][i0 + m - 1].copy() for j in range(nc)]
        i0 += m
    return results


def map_rows(fun: ca.Function, args, *, cache: dict, key, compile: Callable | None = None
             ) -> np.ndarray:
    """``fun`` at every row of its arguments, through a cached map of :data:`CHUNK` rows.

    Parameters
    ----------
    fun : casadi.Function
        One output; every input a column vector.
    args : sequence of ndarray
        One array per input, shaped (N,) or (N, rows).
    cache : dict
        Where the map is kept (a plant's ``cache``).
    key : hashable
        Cache key of this map.
    compile : callable, optional
        Applied to the map once (e.g. :func:`hydraulics.build_cache.compiled`).

    Returns
    -------
    ndarray (N, rows of the output)
    """
    N = int(np.asarray(args[0]).shape[0])
    fmap = cache.get(key)
    if fmap is None:
        fmap = fun.map(CHUNK)
        if compile is not None:
            fmap = compile(fmap)
        cache[key] = fmap
    n_pad = -(-N // CHUNK) * CHUNK

    def padded(a):
        # pad with copies of the last row (finite, cheap) and cut the result back
        a = np.asarray(a, dtype=float).reshape(N, -1)
        out = np.empty((n_pad, a.shape[1]))
        out[:N] = a
        out[N:] = a[-1]
        return out

    ins = [padded(a) for a in args]
    out = np.empty((n_pad, fun.size1_out(0)))
    for i0 in range(0, n_pad, CHUNK):
        sl = slice(i0, i0 + CHUNK)
        call(fmap, [a[sl] for a in ins], [out[sl]])
    return out[:N]


__all__ = ["CHUNK", "call", "map_rows", "piece_function", "pieces", "run_horizon"]

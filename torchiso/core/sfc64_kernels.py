"""The numba loops of :mod:`.sfc64`: NumPy's SFC64 step, its words, and ``U[0, 1)`` numbers made
from them in the same pass (imported only where numba is installed, on a first large draw)."""

import numpy as np
from numba import njit

__all__ = ["unit32", "unit64", "unit_ranges", "words"]

# unsigned constants: an int64 in a uint64 expression would make numba compute in float64
_U = np.uint64
S3, S11, S24, S32, S40, ONE = _U(3), _U(11), _U(24), _U(32), _U(40), _U(1)
M24, M53 = _U((1 << 24) - 1), _U((1 << 53) - 1)
F24, F53 = np.float32(2.0**-24), np.float64(2.0**-53)

@njit(inline="always")
def step(a, b, c, w):
    """One SFC64 step of the state ``a, b, c, w``: ``tmp = a + b + w++; a = b ^ (b >> 11);
    b = c + (c << 3); c = rotl(c, 24) + tmp``, then the word ``tmp``."""
    tmp = a + b + w
    return b ^ (b >> S11), c + (c << S3), ((c << S24) | (c >> S40)) + tmp, w + ONE, tmp


@njit(inline="always")
def pairs32(a, b, c, w, tmp, dst):
    """``dst`` (even length) filled two float32 numbers a word; returns the state and last word.
    (Indexing a slice from 0 lets the loop run as fast as :func:`unit32`'s; an offset index of
    unknown sign kept a wraparound test in the chain, 1.8x slower.)"""
    for i in range(dst.shape[0] // 2):
        a, b, c, w, tmp = step(a, b, c, w)
        dst[2 * i] = np.float32(tmp & M24) * F24
        dst[2 * i + 1] = np.float32((tmp >> S32) & M24) * F24
    return a, b, c, w, tmp


@njit(inline="always")
def ones64(a, b, c, w, tmp, dst):
    """``dst`` filled one float64 number a word; returns the state and the last word."""
    for i in range(dst.shape[0]):
        a, b, c, w, tmp = step(a, b, c, w)
        dst[i] = np.float64(tmp & M53) * F53
    return a, b, c, w, tmp


@njit(cache=True)
def words(state, out):
    """The next words into ``out (n,) uint64``; ``state (4,) uint64`` advanced in place."""
    a, b, c, w = state[0], state[1], state[2], state[3]
    for i in range(out.shape[0]):
        a, b, c, w, out[i] = step(a, b, c, w)
    state[0], state[1], state[2], state[3] = a, b, c, w


@njit(cache=True)
def unit32(state, out):
    """``U[0, 1)`` float32 numbers into ``out``: number ``2i`` from the low half of word ``i``,
    ``2i + 1`` from its high half (NumPy's int32 view), the low 24 bits of each times 2^-24."""
    a, b, c, w = state[0], state[1], state[2], state[3]
    n = out.shape[0]
    a, b, c, w, tmp = pairs32(a, b, c, w, _U(0), out[: n - n % 2])
    if n % 2:
        a, b, c, w, tmp = step(a, b, c, w)
        out[n - 1] = np.float32(tmp & M24) * F24
    state[0], state[1], state[2], state[3] = a, b, c, w


@njit(cache=True)
def unit64(state, out):
    """``U[0, 1)`` float64 numbers into ``out``, one a word: its low 53 bits times 2^-53."""
    a, b, c, w = state[0], state[1], state[2], state[3]
    a, b, c, w, _tmp = ones64(a, b, c, w, _U(0), out)
    state[0], state[1], state[2], state[3] = a, b, c, w


@njit(cache=True)
def unit_ranges(state, n, per_word, lo, hi, out):
    """Of the next ``n`` numbers (``per_word`` a word: 2 for float32, 1 for float64), those in the
    sorted, disjoint ranges ``[lo[r], hi[r])`` into ``out``, in order, as :func:`unit32` /
    :func:`unit64` make them; the other words are stepped over, all of the ``n`` numbers' words
    made."""
    a, b, c, w = state[0], state[1], state[2], state[3]
    made = 0  # words made so far
    tmp = _U(0)  # the last word made
    at = 0
    for r in range(lo.shape[0]):
        k, end = lo[r], hi[r]
        first = k // per_word
        if first < made - 1 or first >= made:
            while made < first:  # the words before the range's first
                a, b, c, w, tmp = step(a, b, c, w)
                made += 1
        if per_word == 1:
            a, b, c, w, tmp = ones64(a, b, c, w, tmp, out[at : at + end - k])
            made += end - k
            at += end - k
            continue
        if k % 2 == 1:  # the high half of a word
            if made == first:
                a, b, c, w, tmp = step(a, b, c, w)
                made += 1
            out[at] = np.float32((tmp >> S32) & M24) * F24
            at += 1
            k += 1
        pairs = (end - k) // 2
        a, b, c, w, tmp = pairs32(a, b, c, w, tmp, out[at : at + 2 * pairs])
        made += pairs
        at += 2 * pairs
        k += 2 * pairs
        if k < end:  # the low half of a last word
            a, b, c, w, tmp = step(a, b, c, w)
            made += 1
            out[at] = np.float32(tmp & M24) * F24
            at += 1
    while made < (n + per_word - 1) // per_word:
        a, b, c, w, tmp = step(a, b, c, w)
        made += 1
    state[0], state[1], state[2], state[3] = a, b, c, w

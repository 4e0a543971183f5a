"""numpy's PCG64 uniforms drawn inside kernels, bit for bit, on the generator's own state.

``words`` is a ``uint64`` array of 4 over a ``numpy.random.PCG64``'s state memory (the low and
high halves of its 128-bit state, then of its increment: :func:`swarmsim.rng.state_words`).
:func:`next_double` advances it in place exactly as ``Generator.random`` does (``state = state *
MULTIPLIER + inc`` mod 2**128, the XSL-RR output of the new state, its top 53 bits times
2**-53), so a kernel's draws and the generator's own, before or after, are one stream.
"""

from __future__ import annotations

import numpy as np

from swarmsim.jit import inner, kernel

#: PCG64's 128-bit multiplier, its high and low halves.
MULTIPLIER_HIGH, MULTIPLIER_LOW = np.uint64(2549297995355413924), np.uint64(4865540595714422341)
_LOW32 = np.uint64(0xFFFFFFFF)
_S32, _S11, _S58, _S63, _S64 = np.uint64(32), np.uint64(11), np.uint64(58), np.uint64(63), np.uint64(64)
_UNIT = 1.0 / 9007199254740992.0  # 2**-53


@inner(inline="always")
def _mulhi(a, b):
    """The high 64 bits of the 128-bit product of two uint64."""
    a_lo, a_hi = a & _LOW32, a >> _S32
    b_lo, b_hi = b & _LOW32, b >> _S32
    p0, p1, p2 = a_lo * b_lo, a_lo * b_hi, a_hi * b_lo
    mid = (p0 >> _S32) + (p1 & _LOW32) + (p2 & _LOW32)
    return a_hi * b_hi + (p1 >> _S32) + (p2 >> _S32) + (mid >> _S32)


@inner(inline="always")
def _step(lo, hi, inc_lo, inc_hi):
    """The state after ``(hi, lo)``: ``state * MULTIPLIER + inc`` mod 2**128, as (lo, hi)."""
    new_hi = _mulhi(lo, MULTIPLIER_LOW) + hi * MULTIPLIER_LOW + lo * MULTIPLIER_HIGH
    new_lo = lo * MULTIPLIER_LOW
    out_lo = new_lo + inc_lo
    carry = np.uint64(1) if out_lo < new_lo else np.uint64(0)
    return out_lo, new_hi + inc_hi + carry


@inner(inline="always")
def _double(lo, hi):
    """The uniform of state ``(hi, lo)``: XSL-RR (``rotr(hi ^ lo, hi >> 58)``), top 53 bits, * 2**-53."""
    x = hi ^ lo
    rot = hi >> _S58
    out = (x >> rot) | (x << ((_S64 - rot) & _S63))
    return np.float64(np.int64(out >> _S11)) * _UNIT  # < 2**53: exact, and one instruction as int64


@inner(inline="always")
def next_double(words):
    """The next uniform in [0, 1) of the stream ``words`` (advanced in place)."""
    lo, hi = _step(words[0], words[1], words[2], words[3])
    words[0], words[1] = lo, hi
    return _double(lo, hi)


@inner(inline="always")
def fill(words, out):
    """``out[:] = Generator.random(len(out))`` of the stream ``words`` (advanced in place)."""
    lo, hi, inc_lo, inc_hi = words[0], words[1], words[2], words[3]
    for k in range(len(out)):
        lo, hi = _step(lo, hi, inc_lo, inc_hi)
        out[k] = _double(lo, hi)
    words[0], words[1] = lo, hi


@kernel("f8[::1](u8[::1], i8)")
def random(words, n):
    """``Generator.random(n)`` drawn from the stream ``words`` (advanced in place)."""
    out = np.empty(n)
    fill(words, out)
    return out

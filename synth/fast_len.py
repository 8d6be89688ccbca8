"""Transform lengths that pocketfft computes without Bluestein's algorithm.

:func:`next_fast_len` is ``scipy.fft.next_fast_len`` (pocketfft's ``good_size``): the
smallest n ≥ target whose prime factors are all radices of pocketfft's transforms —
2, 3, 5 for a real transform (``real=True``, ``good_size_real``), 2, 3, 5, 7, 11 for a
complex one (``good_size_cmplx``).  Written out so that the ideal chain's modules
(the harmonic balance and the sensor, which transform with ``numpy.fft``: the same
pocketfft, bit for bit) need not import ``scipy.fft``, whose package brings
scipy.special and scipy's array-API layer (~15 % of a dataset worker's imports, on
the path to the first shard).  tests/test_fast_len.py compares it with scipy's.
"""

from __future__ import annotations

from functools import lru_cache

_REAL = (2, 3, 5)
_COMPLEX = (2, 3, 5, 7, 11)


def _smooth(n: int, primes: tuple[int, ...]) -> bool:
    for p in primes:
        while n % p == 0:
            n //= p
    return n == 1


@lru_cache(maxsize=256)
def next_fast_len(target: int, real: bool = False) -> int:
    """The smallest n ≥ ``target`` whose prime factors are 2, 3, 5 (``real``) or 2, 3, 5,
    7, 11 (as ``scipy.fft.next_fast_len(target, real)``)."""
    if isinstance(target, bool) or int(target) != target or target < 1:
        raise ValueError(f"next_fast_len: target = {target!r} must be a whole number >= 1")
    n = int(target)
    primes = _REAL if real else _COMPLEX
    while not _smooth(n, primes):
        n += 1
    return n

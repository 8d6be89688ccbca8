"""pytest plugin: list the comparisons whose default absolute tolerance hides the relative one.

``np.allclose`` passes when |a − b| ≤ atol + rtol |b| with atol = 1e-8 unless given, and
``pytest.approx(x, rel=r)`` accepts max(r |x|, 1e-12).  For SI quantities of gear physics
(compliances ~1e-9 m/N, deflections ~1e-6 m) the default atol is then the real tolerance,
and a test can pass whatever the code returns.  This plugin wraps both during a test run and
writes every call site (test file:line) where the default absolute tolerance is more than 10×
the relative one the test asked for:

    PYTHONPATH=benchmarks python -m pytest -p tolerance_audit -p no:cacheprovider tests/test_x.py

The list goes to ``$TOLERANCE_AUDIT_OUT`` (default ``tolerance_audit.txt`` in the working
directory), one site a line with the magnitude compared and the stated tolerance.  Mend a
site by giving ``atol=0`` / ``abs=0`` (or an absolute tolerance the physics justifies).
"""

from __future__ import annotations

import collections
import os
import sys

import numpy as np
import pytest

_SITES: collections.Counter = collections.Counter()
_APPROX, _ALLCLOSE = pytest.approx, np.allclose


def _site() -> str | None:
    f = sys._getframe(2)
    while f is not None and f"{os.sep}tests{os.sep}" not in f.f_code.co_filename:
        f = f.f_back
    return None if f is None else f"{os.path.basename(f.f_code.co_filename)}:{f.f_lineno}"


def _note(kind: str, values, rel: float, default_abs: float) -> None:
    try:
        size = float(np.nanmax(np.abs(np.asarray(values, dtype=float))))
    except (TypeError, ValueError):
        return
    if 0 < size and 10 * rel * size < default_abs and (site := _site()):
        what = f"|value| <= {size:.2g}, rel {rel:g}: default abs {default_abs:g}"
        _SITES[(site, kind, what)] += 1


def approx(expected, rel=None, abs=None, nan_ok=False):
    if rel is not None and abs is None:
        _note("pytest.approx", expected, rel, 1e-12)
    return _APPROX(expected, rel=rel, abs=abs, nan_ok=nan_ok)


def allclose(a, b, rtol=1e-05, atol=None, equal_nan=False):
    if atol is None:
        _note("np.allclose", b, rtol, 1e-8)
    return _ALLCLOSE(a, b, rtol=rtol, atol=1e-8 if atol is None else atol, equal_nan=equal_nan)


pytest.approx = approx
np.allclose = allclose


def pytest_sessionfinish(session) -> None:
    path = os.environ.get("TOLERANCE_AUDIT_OUT", "tolerance_audit.txt")
    with open(path, "w") as fh:
        for (site, kind, what), n in sorted(_SITES.items()):
            fh.write(f"{site}\t{kind}\t{what}\t{n} call(s)\n")
    print(f"\ntolerance_audit: {len(_SITES)} comparison(s) listed in {path}")

"""Settings of the fuzz suite (``test/core/test_fuzz_*.py``, ``test/ros/test_fuzz_*.py``; hypothesis).

Every fuzz test is decorated with :func:`fuzz`: a fixed seed (``derandomize``: the same examples
on every run, so a failure in CI reproduces), a bounded number of examples chosen so each test
takes a few seconds, no deadline (a slow example on a busy machine is not a failure) and no
example database (nothing written into the working tree). Two environment variables run it
longer by hand:

* ``IFOADRC_FUZZ_EXAMPLES=N``: N examples per test instead of the test's own bound;
* ``IFOADRC_FUZZ_SEED=S``: seed S (an integer) instead of the fixed one, to explore new examples.

For example ``IFOADRC_FUZZ_EXAMPLES=2000 IFOADRC_FUZZ_SEED=7 .venv/bin/python -m pytest -q -p no:cacheprovider
test/core/test_fuzz_*.py test/ros/test_fuzz_*.py`` (add ``--timeout 0``: the per-test limit of
setup.cfg is for the bounded suite). A failure prints the smallest failing input hypothesis found.
"""
from __future__ import annotations

import os

from hypothesis import HealthCheck, seed, settings

__all__ = ["fuzz", "examples"]


def examples(n: int) -> int:
    """The number of examples of a test whose own bound is ``n`` (``IFOADRC_FUZZ_EXAMPLES`` wins)."""
    raw = os.environ.get("IFOADRC_FUZZ_EXAMPLES", "").strip()
    return int(raw) if raw else n


def fuzz(n: int):
    """Decorator: hypothesis settings of the suite for a test of ``n`` examples (see the module)."""
    raw_seed = os.environ.get("IFOADRC_FUZZ_SEED", "").strip()
    conf = settings(max_examples=examples(n), deadline=None, database=None, derandomize=not raw_seed,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.filter_too_much, HealthCheck.function_scoped_fixture],
                    print_blob=True)

    def apply(test):
        test = conf(test)
        return seed(int(raw_seed))(test) if raw_seed else test

    return apply

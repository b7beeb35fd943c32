"""The one exception type of the bag layer."""
from __future__ import annotations


class BagError(Exception):
    """A bag that cannot be read or written as asked.

    The message is one line that names the file and the problem, ready to print for a user
    (``ifoadrc bag ...`` and the scorer print it and exit non-zero, without a traceback).
    """

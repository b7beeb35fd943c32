"""The paper's closed forms for the Section IV/V loop (m = n = 2, ``G = b/(s(s + a_o))``,
``beta = (3 w_o, 3 w_o^2, w_o^3)``), as printed and, where the print is wrong or assumes
``b = b0``, in a form valid for any ``b``.

``S`` below is ``s^gamma``; every function takes ``w_rad_s`` (> 0) and returns the complex value
at ``s = j w``.

Checked against the numeric solve of the loop equations (``_loop.solve_loop``) and by computer
algebra:

* ``eq_57_`` (P_ifo) is right for every b (b enters only through N1 and the first term of D1);
* ``eq_60`` (P_fo) is right for ``b = b0`` only: the first term of D2 must carry ``b0``, i.e.
  ``D2 = b0 s (a_o + s)(S + w_o)^3 + (b S^2 - b0 s^2 - a_o b0 s) w_o^3`` (printed: ``b s ...``);
* ``eq_57_1`` (the FO-ESO estimates): ``Z3`` has ``w_o^3 s^{2 gamma} Y`` in the numerator,
  printed ``w_o^3 s^2 Y`` (copied from the IFO expression ``eq_57``);
* ``P_io`` (Section V) and ``Delta`` (``eq_44``, ``eq_66``) are printed for ``b = b0``;
  their general forms follow from the corrected P's.
"""
from __future__ import annotations

import numpy as np

_FORMS = ("printed", "general")


def _s(w_rad_s, gamma: float):
    w = np.asarray(w_rad_s, dtype=float)
    s = 1j * w
    S = w ** gamma * np.exp(0.5j * np.pi * gamma)
    return s, S


def _check(form: str) -> None:
    if form not in _FORMS:
        raise ValueError(f"form={form!r} is not allowed: choose 'printed' or 'general'")


def eso_den_ifo(w_rad_s, omega_o: float, gamma: float):
    """IFO-ESO characteristic function ``s^{2+gamma} + 3 w_o s^2 + 3 w_o^2 s^gamma + w_o^3``
    (the denominator of ``eq_57``; ``eq_32_`` with m = n = 2).

    Parameters
    ----------
    w_rad_s : ndarray
        Frequencies (rad/s).
    omega_o : float
        Observer bandwidth omega_o (rad/s).
    gamma : float
        Fractional order gamma.

    Returns
    -------
    ndarray, complex
        The response on ``w_rad_s``.
    """
    s, S = _s(w_rad_s, gamma)
    return s ** 2 * S + 3 * omega_o * s ** 2 + 3 * omega_o ** 2 * S + omega_o ** 3


def p_ifo(w_rad_s, a_o: float, omega_o: float, gamma: float, b: float, b0: float | None = None):
    """``P_ifo = Y/U0 = N1/D1`` (``eq_57_``), valid for any b:
    ``N1 = b (s^{2+g} + 3 s^2 w_o + 3 s^g w_o^2 + w_o^3)``,
    ``D1 = b w_o^2 s^g (-3 s^2 + 3 s^{2g} + s^g w_o) + a_o b0 s^{1+g} (s^{2g} + 3 s^g w_o + 3 w_o^2)
    + b0 s^{2+g} (s^{2g} + 3 s^g w_o + 3 w_o^2)``.

    Parameters
    ----------
    w_rad_s : ndarray
        Frequencies (rad/s).
    a_o : float
        Plant pole a_o (1/s) of ``b / (s (s + a_o))``.
    omega_o : float
        Observer bandwidth omega_o (rad/s).
    gamma : float
        Fractional order gamma.
    b : float
        True high-frequency gain of the plant.
    b0 : float, optional
        Nominal gain of the ESO (default b).

    Returns
    -------
    ndarray, complex
        The response on ``w_rad_s``.
    """
    b0 = b if b0 is None else b0
    s, S = _s(w_rad_s, gamma)
    N1 = b * eso_den_ifo(w_rad_s, omega_o, gamma)
    poly = S ** 2 + 3 * S * omega_o + 3 * omega_o ** 2
    D1 = (b * omega_o ** 2 * S * (-3 * s ** 2 + 3 * S ** 2 + S * omega_o)
          + a_o * b0 * s * S * poly + b0 * s ** 2 * S * poly)
    return N1 / D1


def p_fo(w_rad_s, a_o: float, omega_o: float, gamma: float, b: float, b0: float | None = None,
         form: str = "printed"):
    """``P_fo = N2/D2`` (``eq_60``): ``N2 = b (s^g + w_o)^3``,
    ``D2 = b s (a_o + s)(s^g + w_o)^3 + (b s^{2g} - b0 s^2 - a_o b0 s) w_o^3`` as printed;
    ``form="general"`` uses ``b0`` in the first term of D2 (the misprint, see module doc).

    Parameters
    ----------
    w_rad_s : ndarray
        Frequencies (rad/s).
    a_o : float
        Plant pole a_o (1/s) of ``b / (s (s + a_o))``.
    omega_o : float
        Observer bandwidth omega_o (rad/s).
    gamma : float
        Fractional order gamma.
    b : float
        True high-frequency gain of the plant.
    b0 : float, optional
        Nominal gain of the ESO (default b).
    form : {"printed", "general"}
        The expression as printed in the paper or the general one (see the module docstring).

    Returns
    -------
    ndarray, complex
        The response on ``w_rad_s``.
    """
    _check(form)
    b0 = b if b0 is None else b0
    s, S = _s(w_rad_s, gamma)
    lead = b if form == "printed" else b0
    N2 = b * (S + omega_o) ** 3
    D2 = lead * s * (a_o + s) * (S + omega_o) ** 3 + (b * S ** 2 - b0 * s ** 2 - a_o * b0 * s) * omega_o ** 3
    return N2 / D2


def p_io(w_rad_s, a_o: float, omega_o: float, b: float = 1.0, b0: float | None = None,
         form: str = "printed"):
    """``P_io = (s + w_o)^3 / (s (a_o + s)(s + w_o)^3 - a_o w_o^3 s)`` (Section V, b = b0);
    ``form="general"``: ``b (s + w_o)^3 / (b0 s (a_o + s)(s + w_o)^3 + (b s^2 - b0 s^2 - a_o b0 s) w_o^3)``.

    Parameters
    ----------
    w_rad_s : ndarray
        Frequencies (rad/s).
    a_o : float
        Plant pole a_o (1/s) of ``b / (s (s + a_o))``.
    omega_o : float
        Observer bandwidth omega_o (rad/s).
    b : float
        True high-frequency gain of the plant.
    b0 : float, optional
        Nominal gain of the ESO (default b).
    form : {"printed", "general"}
        The expression as printed in the paper or the general one (see the module docstring).

    Returns
    -------
    ndarray, complex
        The response on ``w_rad_s``.
    """
    _check(form)
    b0 = b if b0 is None else b0
    s = 1j * np.asarray(w_rad_s, dtype=float)
    if form == "printed":
        return (s + omega_o) ** 3 / (s * (a_o + s) * (s + omega_o) ** 3 - a_o * omega_o ** 3 * s)
    return b * (s + omega_o) ** 3 / (b0 * s * (a_o + s) * (s + omega_o) ** 3
                                     + (b * s ** 2 - b0 * s ** 2 - a_o * b0 * s) * omega_o ** 3)


def z1_over_y_ifo(w_rad_s, a_o: float, omega_o: float, gamma: float, b: float = 1.0,
                  b0: float | None = None, form: str = "printed"):
    """IFO ``Z1/Y`` with the plant substituted (Section V, b = b0):
    ``(s^{2+g} + 3 w_o s^2 + a_o s^{1+g} + 3 w_o^2 s^g + w_o^3) / (s^{2+g} + 3 w_o s^2 + 3 w_o^2 s^g + w_o^3)``;
    ``form="general"``: the term ``s^{1+g}(s + a_o)`` carries ``b0/b``.

    Parameters
    ----------
    w_rad_s : ndarray
        Frequencies (rad/s).
    a_o : float
        Plant pole a_o (1/s) of ``b / (s (s + a_o))``.
    omega_o : float
        Observer bandwidth omega_o (rad/s).
    gamma : float
        Fractional order gamma.
    b : float
        True high-frequency gain of the plant.
    b0 : float, optional
        Nominal gain of the ESO (default b).
    form : {"printed", "general"}
        The expression as printed in the paper or the general one (see the module docstring).

    Returns
    -------
    ndarray, complex
        The response on ``w_rad_s``.
    """
    _check(form)
    b0 = b if b0 is None else b0
    s, S = _s(w_rad_s, gamma)
    ratio = 1.0 if form == "printed" else b0 / b
    den = eso_den_ifo(w_rad_s, omega_o, gamma)
    num = 3 * omega_o * s ** 2 + 3 * omega_o ** 2 * S + omega_o ** 3 + ratio * S * s * (s + a_o)
    return num / den


def z1_over_y_fo(w_rad_s, a_o: float, omega_o: float, gamma: float, b: float = 1.0,
                 b0: float | None = None):
    """FO ``Z1/Y`` with the plant substituted (from ``eq_57_1``, any b):
    ``(3 w_o s^{2g} + 3 w_o^2 s^g + w_o^3 + (b0/b) s^g s (s + a_o)) / (s^g + w_o)^3``.

    Parameters
    ----------
    w_rad_s : ndarray
        Frequencies (rad/s).
    a_o : float
        Plant pole a_o (1/s) of ``b / (s (s + a_o))``.
    omega_o : float
        Observer bandwidth omega_o (rad/s).
    gamma : float
        Fractional order gamma.
    b : float
        True high-frequency gain of the plant.
    b0 : float, optional
        Nominal gain of the ESO (default b).

    Returns
    -------
    ndarray, complex
        The response on ``w_rad_s``.
    """
    b0 = b if b0 is None else b0
    s, S = _s(w_rad_s, gamma)
    num = 3 * omega_o * S ** 2 + 3 * omega_o ** 2 * S + omega_o ** 3 + (b0 / b) * S * s * (s + a_o)
    return num / (S + omega_o) ** 3


def z1_over_y_io(w_rad_s, a_o: float, omega_o: float, b: float = 1.0, b0: float | None = None,
                 form: str = "printed"):
    """IO ``Z1/Y`` (Section V, b = b0):
    ``(s^3 + (3 w_o + a_o) s^2 + 3 w_o^2 s + w_o^3) / (s + w_o)^3``; general: ``a_o s^2``, ``s^3``
    carry ``b0/b``.

    Parameters
    ----------
    w_rad_s : ndarray
        Frequencies (rad/s).
    a_o : float
        Plant pole a_o (1/s) of ``b / (s (s + a_o))``.
    omega_o : float
        Observer bandwidth omega_o (rad/s).
    b : float
        True high-frequency gain of the plant.
    b0 : float, optional
        Nominal gain of the ESO (default b).
    form : {"printed", "general"}
        The expression as printed in the paper or the general one (see the module docstring).

    Returns
    -------
    ndarray, complex
        The response on ``w_rad_s``.
    """
    _check(form)
    b0 = b if b0 is None else b0
    s = 1j * np.asarray(w_rad_s, dtype=float)
    ratio = 1.0 if form == "printed" else b0 / b
    return (ratio * s ** 2 * (s + a_o) + 3 * omega_o * s ** 2 + 3 * omega_o ** 2 * s + omega_o ** 3) / (s + omega_o) ** 3


def delta_ifo(w_rad_s, a_o: float, omega_o: float, gamma: float):
    """``Delta_ifo = N3/D3`` (``eq_44``, b = b0):
    ``N3 = a_o s (s^{2g} + 3 w_o s^g + 3 w_o^2)``,
    ``D3 = N3 + s^g (s^{2+g} + 3 w_o s^2 + 3 w_o^2 s^g + w_o^3)``.

    Parameters
    ----------
    w_rad_s : ndarray
        Frequencies (rad/s).
    a_o : float
        Plant pole a_o (1/s) of ``b / (s (s + a_o))``.
    omega_o : float
        Observer bandwidth omega_o (rad/s).
    gamma : float
        Fractional order gamma.

    Returns
    -------
    ndarray, complex
        The response on ``w_rad_s``.
    """
    s, S = _s(w_rad_s, gamma)
    N3 = a_o * s * (S ** 2 + 3 * omega_o * S + 3 * omega_o ** 2)
    D3 = N3 + S * eso_den_ifo(w_rad_s, omega_o, gamma)
    return N3 / D3


def delta_fo(w_rad_s, a_o: float, omega_o: float, gamma: float):
    """``Delta_fo = N4/D4`` (``eq_66``, b = b0):
    ``N4 = w_o^3 s^g - s^g (s^g + w_o)^3 + (a_o s + s^2)(s^{2g} + 3 w_o s^g + 3 w_o^2)``,
    ``D4 = w_o^3 s^g + (a_o s + s^2)(s^{2g} + 3 w_o s^g + 3 w_o^2)``.

    Parameters
    ----------
    w_rad_s : ndarray
        Frequencies (rad/s).
    a_o : float
        Plant pole a_o (1/s) of ``b / (s (s + a_o))``.
    omega_o : float
        Observer bandwidth omega_o (rad/s).
    gamma : float
        Fractional order gamma.

    Returns
    -------
    ndarray, complex
        The response on ``w_rad_s``.
    """
    s, S = _s(w_rad_s, gamma)
    poly = S ** 2 + 3 * omega_o * S + 3 * omega_o ** 2
    N4 = omega_o ** 3 * S - S * (S + omega_o) ** 3 + (a_o * s + s ** 2) * poly
    D4 = omega_o ** 3 * S + (a_o * s + s ** 2) * poly
    return N4 / D4


def delta_o(w_rad_s, p, order: float):
    """``Delta_o = 1 - (jw)^order P(jw)`` (``eq_43``); order = n gamma (FO/IFO) or m (IO).

    Parameters
    ----------
    w_rad_s : ndarray
        Frequencies (rad/s).
    p : ndarray, complex
        ``P = Y/U0`` on the grid.
    order : float
        Order of the ideal model ``1/s^order``: n gamma (FO/IFO) or m (IO).

    Returns
    -------
    ndarray, complex
        Delta_o on ``w_rad_s``.
    """
    w = np.asarray(w_rad_s, dtype=float)
    return 1.0 - w ** order * np.exp(0.5j * np.pi * order) * np.asarray(p)


def mse(delta):
    """``e_o(w) = |Delta_o(w)|^2`` (``eq_43``).

    Parameters
    ----------
    delta : ndarray, complex
        Model error Delta_o.

    Returns
    -------
    ndarray
        e_o = |Delta_o|^2.
    """
    return np.abs(np.asarray(delta)) ** 2

"""Loop equations of IO-, FO- and IFO-ADRC with an LTI plant, solved per frequency.

Every block of the loop is linear, so at each frequency the loop is a complex linear system
``M(w) x = B(w) v`` in the unknowns ``x = [Y, U, U0, Z_1 .. Z_{n+1}, (Q)]`` and the exogenous
inputs ``v = [R, D, V, Y_in]`` (plus an output-only unknown W, see below) (reference, plant disturbance, loop-break injection, measured
output when the controller is analysed alone). The rows are, with ``E = Y - Z_1``:

* plant ``eq_6``/``eq_7``: ``(s^m + a_{m-1} s^{m-1} + ... + a_0) Y = b U + D``;
* observer rows (``eq_10`` for IFO, ``eq_56`` for FO, ``eq:IO-ESO2`` for IO) in integral form,
  ``Z_i = s^{-rho} (Z_{i+1} + beta_i E + [i = n] (b0 U + Q))``, ``Z_{n+1} = s^{-rho} beta_{n+1} E``,
  ``rho = gamma`` (FO, IFO) or 1 (IO);
* IFO only, ``eq:ABC``: ``Q = (s^gamma - s^{m - n gamma + gamma}) Z_n``;
* control law ``eq_8_`` (IFO) ``b0 U = U0 - Q - Z_{n+1}``, or ``b0 U = U0 - Z_{n+1}`` (FO, IO);
* model error (an output only): ``W = U0 - (jw)^order Y``, so ``Delta_o = W/U0`` (``eq_43``;
  the ideal model ``1/s^order`` is continuous even when the loop's operators are discrete);
* auxiliary law ``eq_12`` / ``eq_13``:
  ``U0 = kp (R - Z_1) + sum_i kd_i ([s^i R] - D_i) [+ s^{n gamma} R or s^m R]`` with
  ``D_i = s^i Z_1`` (the derivative of z_1, as written in the paper) or ``Z_{i+1}`` (IO only:
  the observer's own estimate of y^(i), the textbook linear ADRC).

Every ``s^r`` is taken from an *operator* ``op(r) -> complex array on the grid``, so the same
equations give the continuous loop (``op(r) = (j w)^r``) and the loop with discretized
fractional operators (``op(r)`` = frequency response of the discrete ``s^r`` filter at
``exp(j w ts)``); the plant enters as its frequency response (continuous or ZOH).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..observers import ESOConfig
from ..statespace import solve_equilibrated, ss_freqresp
from ..validation import ALGORITHMS
from ._lti import plant_ss_zoh
from ._operators import ContinuousOperator, LaplaceOperator, Operator

_DERIVATIVES = ("z1", "observer")


@dataclass(frozen=True)
class ADRCLoop:
    """One ADRC loop: plant ``b / (s^m + a_{m-1} s^{m-1} + ... + a_0)`` and its controller.

    kind: ``"io"``, ``"fo"`` or ``"ifo"``.
    plant_a: ``(a_0, a_1, ..., a_{m-1})``; ``m = len(plant_a)``. Section V: ``(0, a_o)``.
    plant_b: the true high-frequency gain ``b``; b0: its nominal value used by the ESO.
    omega_o_rad_s: observer bandwidth, gains ``beta_i = C(n+1, i) omega_o^i``; or ``betas`` explicitly
        (give exactly one; validated by ``ifoadrc_core.observers.ESOConfig``, the ESO's own rules).
    gamma: fractional order (FO/IFO, in (0, 1)); IO uses 1.
    n: observer order (``n+1`` states); default m.
    kp, kd: auxiliary law gains, ``u0 = kp (r - z1) + sum_i kd[i-1] (r^(i) - z1^(i))``; the IO
        PD ``C_pd = K_ip (1 + K_id s)`` is ``kp = K_ip, kd = (K_ip K_id,)``.
    derivative: ``"z1"`` (differentiate z_1: ``s^i Z_1``, the paper's ``C_pd(s) Z_1``) or
        ``"observer"`` (IO only: use ``z_{i+1}``).
    reference_derivatives: feed ``r^(i)`` into the kd terms (``kd_i (r^(i) - z1^(i))``); False
        (default) is the controller without supplied reference derivatives, ``- kd_i z1^(i)``.
    feedforward: add the reference derivative ``r^(n gamma)`` (``r^(m)`` for IO).
    """

    kind: str
    plant_a: tuple[float, ...]
    plant_b: float
    b0: float
    omega_o_rad_s: float | None = None
    gamma: float | None = None
    n: int | None = None
    betas: tuple[float, ...] | None = None
    kp: float = 0.0
    kd: tuple[float, ...] = ()
    derivative: str = "z1"
    reference_derivatives: bool = False
    feedforward: bool = False
    _gains: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.kind not in ALGORITHMS:
            raise ValueError(f"kind={self.kind!r} is not allowed: choose one of {', '.join(ALGORITHMS)}")
        object.__setattr__(self, "plant_a", tuple(float(a) for a in self.plant_a))
        object.__setattr__(self, "kd", tuple(float(k) for k in self.kd))
        m = len(self.plant_a)
        if m < 1:
            raise ValueError("plant_a=() is out of range: the plant needs m >= 1 coefficients a_0..a_{m-1}")
        if not math.isfinite(self.plant_b) or self.plant_b == 0.0:
            raise ValueError(f"plant_b={self.plant_b!r} is out of range: b must be finite and nonzero")
        # the observer's rules (orders, gains, b0) are the ESO's own: ESOConfig validates them
        cfg = ESOConfig(kind=self.kind, b0=self.b0, ts_s=1.0, omega_o_rad_s=self.omega_o_rad_s,
                        gains=None if self.betas is None else tuple(self.betas),
                        gamma=None if self.kind == "io" else self.gamma, plant_order=m, observer_order=self.n)
        object.__setattr__(self, "gamma", 1.0 if self.kind == "io" else cfg.gamma)
        object.__setattr__(self, "n", cfg.n)
        gains = tuple(cfg.betas)
        object.__setattr__(self, "_gains", gains)
        if self.derivative not in _DERIVATIVES:
            raise ValueError(f"derivative={self.derivative!r} is not allowed: choose 'z1' or 'observer'")
        if self.derivative == "observer" and self.kind != "io":
            raise ValueError("derivative='observer' is only defined for kind='io' (z_{i+1} estimates y^(i))")

    @property
    def m(self) -> int:
        """Plant order."""
        return len(self.plant_a)

    @property
    def gains(self) -> tuple[float, ...]:
        """Observer gains ``(beta_1, ..., beta_{n+1})``."""
        return self._gains

    @property
    def model_order(self) -> float:
        """Order of the ideal model ``1/s^order`` the ESO aims at: ``n gamma`` (FO/IFO) or m (IO)."""
        return float(self.m) if self.kind == "io" else self.n * float(self.gamma)

    @classmethod
    def from_config(cls, config, plant, **options) -> "ADRCLoop":
        """The continuous loop of an ``ifoadrc_core.controllers.ADRCConfig`` (observer, kp, kd,
        derivative) around an ``ifoadrc_core.plants.LTIPlantParams`` (a, b). ``options``:
        ``reference_derivatives``, ``feedforward``.

        Parameters
        ----------
        config : ADRCConfig
            Observer, kp, kd and derivative.
        plant : LTIPlantParams
            The plant (a, b).
        **options
            ``reference_derivatives``, ``feedforward``.

        Returns
        -------
        ADRCLoop
        """
        e = config.eso
        return cls(e.kind, tuple(plant.a), plant.b, e.b0, e.omega_o_rad_s, None if e.kind == "io" else e.gamma,
                   n=e.n, betas=None if e.gains is None else tuple(e.gains), kp=config.kp,
                   kd=tuple(config.kd), derivative=config.derivative, **options)

    def with_gains(self, *, kp: float | None = None, kd: tuple[float, ...] | None = None) -> "ADRCLoop":
        """Copy with other auxiliary-law gains.

        Parameters
        ----------
        kp : float, optional
            New proportional gain.
        kd : tuple of float, optional
            New derivative gains.

        Returns
        -------
        ADRCLoop
        """
        return replace(self, kp=self.kp if kp is None else kp, kd=self.kd if kd is None else tuple(kd))


# ----------------------------------------------------------------------------------------------
# plant


def plant_freqresp(loop: ADRCLoop, w_rad_s: np.ndarray, ts_s: float | None = None) -> np.ndarray:
    """``G(jw) = b / (s^m + ... + a_0)``; with ``ts_s`` the ZOH-discretized plant at ``exp(j w ts)``.

    Parameters
    ----------
    loop : ADRCLoop
        The loop.
    w_rad_s : ndarray
        Frequencies (rad/s).
    ts_s : float, optional
        Sample period (s) of the ZOH plant; continuous if None.

    Returns
    -------
    ndarray, complex
    """
    w = np.asarray(w_rad_s, dtype=float)
    if ts_s is None:
        s = 1j * w
        den = s ** loop.m + sum(a * s ** i for i, a in enumerate(loop.plant_a))
        return loop.plant_b / den
    return ss_freqresp(plant_ss_zoh(loop.plant_b, loop.plant_a, ts_s), w, ts_s)[0, 0]


# ----------------------------------------------------------------------------------------------
# the linear system

_MODES = ("closed", "u0", "u", "controller")
_INPUTS = {"r": 0, "d": 1, "v": 2, "y_in": 3}


def _index(loop: ADRCLoop) -> dict[str, int]:
    n = loop.n
    idx = {"y": 0, "u": 1, "u0": 2}
    for i in range(1, n + 2):
        idx[f"z{i}"] = 2 + i
    if loop.kind == "ifo":
        idx["q"] = n + 4
    idx["w"] = len(idx)  # model error W = U0 - s^order Y, so Delta_o = W/U0 without cancellation
    return idx


def _continuous_power(w: np.ndarray, r: float) -> np.ndarray:
    return w ** r * np.exp(0.5j * np.pi * r)


def _assemble(loop: ADRCLoop, op: Operator, g: np.ndarray, mode: str,
              ideal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Matrices ``M (N,k,k)`` and ``B (N,k,4)`` of the loop equations (see the module docstring)."""
    idx = _index(loop)
    k = len(idx)
    N = g.shape[0]
    M = np.zeros((N, k, k), dtype=complex)
    B = np.zeros((N, k, 4), dtype=complex)
    n, Y, U, U0 = loop.n, idx["y"], idx["u"], idx["u0"]
    row = 0
    # plant
    M[:, row, Y] = 1.0
    if mode in ("closed", "u0"):
        M[:, row, U] = -g
        B[:, row, 1] = g / loop.plant_b
    elif mode == "u":
        B[:, row, 2] = g
        B[:, row, 1] = g / loop.plant_b
    else:
        B[:, row, 3] = 1.0
    row += 1
    # observer rows
    rho = 1.0 if loop.kind == "io" else float(loop.gamma)
    # integral form Z_i = s^-rho (...) (how a discrete ESO is realized), or the equivalent
    # derivative form s^rho Z_i = (...), exact for continuous operators (b0 U and Q then cancel
    # without rounding, eq_8_ in eq_10)
    if getattr(op, "row_form", "integral") == "derivative":
        lead, integ = op(rho), np.ones(N, dtype=complex)
    else:
        lead, integ = np.ones(N, dtype=complex), op(-rho)
    z1 = idx["z1"]
    for i in range(1, n + 2):
        zi, beta = idx[f"z{i}"], loop.gains[i - 1]
        M[:, row, zi] += lead
        if i <= n:
            M[:, row, idx[f"z{i + 1}"]] -= integ
        M[:, row, Y] -= integ * beta
        M[:, row, z1] += integ * beta
        if i == n:
            M[:, row, U] -= integ * loop.b0
            if loop.kind == "ifo":
                M[:, row, idx["q"]] -= integ
        row += 1
    # q-hat (eq:ABC)
    if loop.kind == "ifo":
        g_ = float(loop.gamma)
        M[:, row, idx["q"]] = 1.0
        M[:, row, idx[f"z{n}"]] = -(op(g_) - op(loop.m - n * g_ + g_))
        row += 1
    # control law (eq_8_)
    M[:, row, U] = loop.b0
    M[:, row, U0] = -1.0
    M[:, row, idx[f"z{n + 1}"]] = 1.0
    if loop.kind == "ifo":
        M[:, row, idx["q"]] = 1.0
    row += 1
    # auxiliary law (eq_12 / eq_13)
    M[:, row, U0] = 1.0
    if mode == "u0":
        B[:, row, 2] = 1.0
    else:
        for col, coef in _feedback_terms(loop, op, idx):
            M[:, row, col] += coef
        B[:, row, 0] = _reference_gain(loop, op, N)
    row += 1
    M[:, row, idx["w"]] = 1.0
    M[:, row, Y] = ideal  # (jw)^order: the ideal model stays continuous
    M[:, row, U0] = -1.0
    return M, B


def _feedback_terms(loop: ADRCLoop, op: Operator, idx: dict[str, int]) -> list[tuple[int, np.ndarray]]:
    """``kp Z_1 + sum kd_i D_i`` as (column, coefficient) pairs."""
    terms = [(idx["z1"], np.asarray(loop.kp, dtype=complex))]
    for i, kd in enumerate(loop.kd, start=1):
        if loop.derivative == "observer":
            terms.append((idx[f"z{i + 1}"], np.asarray(kd, dtype=complex)))
        else:
            terms.append((idx["z1"], kd * op(i)))
    return terms


def _reference_gain(loop: ADRCLoop, op: Operator, N: int) -> np.ndarray:
    gain = np.full(N, loop.kp, dtype=complex)
    if loop.reference_derivatives:
        for i, kd in enumerate(loop.kd, start=1):
            gain = gain + kd * op(i)
    if loop.feedforward:
        gain = gain + op(loop.model_order)
    return gain


@dataclass(frozen=True)
class LoopSolution:
    """Solution of the loop equations in one mode: ``x[name]`` per unit of each input."""

    mode: str
    index: dict[str, int]
    x: np.ndarray  # (N, k, 4)
    m_det: np.ndarray  # det M(w), the characteristic function up to a known factor

    def transfer(self, output: str, input_: str) -> np.ndarray:
        """Response of unknown ``output`` (``y``, ``u``, ``u0``, ``z1``.., ``q``, ``w``) to ``input_``
        (``r``, ``d``, ``v``, ``y_in``).

        Parameters
        ----------
        output : str
            An unknown: ``y``, ``u``, ``u0``, ``z1``, ..., ``q``, ``w``.
        input_ : str
            An input: ``r``, ``d``, ``v``, ``y_in``.

        Returns
        -------
        ndarray, complex
            The response on the solution's grid.
        """
        return self.x[:, self.index[output], _INPUTS[input_]]


def solve_loop(loop: ADRCLoop, w_rad_s: np.ndarray, *, mode: str = "closed",
               operator: Operator | None = None, plant_frd: np.ndarray | None = None) -> LoopSolution:
    """Solve the loop equations at every frequency.

    mode: ``"closed"`` (the whole loop), ``"u0"`` (broken at u0: ``U0 = V``), ``"u"`` (broken at
    the plant input: plant driven by V, the controller's ESO fed its own u) or ``"controller"``
    (controller alone, ``Y = Y_in``).
    operator: ``op(r)`` for ``s^r`` (default continuous); plant_frd: plant response on the grid
    (default continuous ``G(jw)``).

    Parameters
    ----------
    loop : ADRCLoop
        The loop.
    w_rad_s : ndarray
        Frequencies (rad/s).
    mode : {"closed", "u0", "u", "controller"}
        Which loop is solved (see above).
    operator : Operator, optional
        ``op(r)`` for ``s^r`` (default continuous ``(jw)^r``), e.g. a :class:`DiscreteOperator`.
    plant_frd : ndarray, optional
        Plant response on the grid (default continuous ``G(jw)``).

    Returns
    -------
    LoopSolution
    """
    if mode not in _MODES:
        raise ValueError(f"mode={mode!r} is not allowed: choose one of {', '.join(_MODES)}")
    w = np.atleast_1d(np.asarray(w_rad_s, dtype=float))
    op = ContinuousOperator(w) if operator is None else operator
    g = plant_freqresp(loop, w) if plant_frd is None else np.asarray(plant_frd, dtype=complex)
    M, B = _assemble(loop, op, g, mode, _continuous_power(w, loop.model_order))
    x = solve_equilibrated(M, B)
    return LoopSolution(mode, _index(loop), x, np.linalg.det(M))


def solve_loop_at(loop: ADRCLoop, s: np.ndarray, *, mode: str = "closed", refine: int = 3) -> LoopSolution:
    """:func:`solve_loop` of the continuous loop at complex points ``s`` (not on the negative
    real axis); refine: extended-precision refinement steps (0 = plain equilibrated solve).

    Parameters
    ----------
    loop : ADRCLoop
        The loop.
    s : ndarray, complex
        Points of the s-plane.
    mode : {"closed", "u0", "u", "controller"}
        Which loop is solved (see above).
    refine : int
        Extended-precision refinement steps.

    Returns
    -------
    LoopSolution
    """
    if mode not in _MODES:
        raise ValueError(f"mode={mode!r} is not allowed: choose one of {', '.join(_MODES)}")
    s = np.atleast_1d(np.asarray(s, dtype=complex))
    op = LaplaceOperator(s)
    den = s ** loop.m + sum(a * s ** i for i, a in enumerate(loop.plant_a))
    M, B = _assemble(loop, op, loop.plant_b / den, mode, op(loop.model_order))
    x = solve_equilibrated(M, B, refine=refine)
    return LoopSolution(mode, _index(loop), x, np.linalg.det(M))


@dataclass(frozen=True)
class LoopResponse:
    """Frequency responses of one loop on the grid ``w_rad_s``.

    p: ``Y/U0`` (``P_ifo``, ``P_fo``, ``P_io``); z1_over_y: ``Z_1/Y`` with the loop broken at u0;
    open_loop: ``L = (kp Z_1 + sum kd_i D_i)/U0``, the paper's ``G_ifo = C_p Z_1/U_0``;
    open_loop_u: loop gain at the plant input, ``-U/V``; closed_loop: ``Y/R``;
    disturbance: ``Y/D``; controller_r, controller_y: ``U/R`` and ``U/Y`` of the controller alone;
    delta: ``Delta_o = 1 - (jw)^order P`` (``eq_43``); mse: ``e_o = |Delta_o|^2``.
    """

    w_rad_s: np.ndarray
    p: np.ndarray
    z1_over_y: np.ndarray
    open_loop: np.ndarray
    open_loop_u: np.ndarray
    closed_loop: np.ndarray
    disturbance: np.ndarray
    controller_r: np.ndarray
    controller_y: np.ndarray
    delta: np.ndarray
    mse: np.ndarray


def loop_response(loop: ADRCLoop, w_rad_s: np.ndarray, *, operator: Operator | None = None,
                  plant_frd: np.ndarray | None = None) -> LoopResponse:
    """All frequency responses of ``loop`` (continuous unless ``operator``/``plant_frd`` are given).

    Parameters
    ----------
    loop : ADRCLoop
        The loop.
    w_rad_s : ndarray
        Frequencies (rad/s).
    operator : Operator, optional
        ``op(r)`` for ``s^r`` (default continuous ``(jw)^r``), e.g. a :class:`DiscreteOperator`.
    plant_frd : ndarray, optional
        Plant response on the grid (default continuous ``G(jw)``).

    Returns
    -------
    LoopResponse
    """
    w = np.atleast_1d(np.asarray(w_rad_s, dtype=float))
    op = ContinuousOperator(w) if operator is None else operator
    g = plant_freqresp(loop, w) if plant_frd is None else np.asarray(plant_frd, dtype=complex)
    kw = dict(operator=op, plant_frd=g)
    s0 = solve_loop(loop, w, mode="u0", **kw)
    idx = s0.index
    fb = sum(coef * s0.x[:, col, 2] for col, coef in _feedback_terms(loop, op, idx))
    p = s0.transfer("y", "v")
    sc = solve_loop(loop, w, mode="closed", **kw)
    su = solve_loop(loop, w, mode="u", **kw)
    sk = solve_loop(loop, w, mode="controller", **kw)
    delta = s0.transfer("w", "v")
    return LoopResponse(
        w_rad_s=w, p=p, z1_over_y=s0.transfer("z1", "v") / p, open_loop=fb,
        open_loop_u=-su.transfer("u", "v"), closed_loop=sc.transfer("y", "r"),
        disturbance=sc.transfer("y", "d"), controller_r=sk.transfer("u", "r"),
        controller_y=sk.transfer("u", "y_in"), delta=delta, mse=np.abs(delta) ** 2)


def open_loop(loop: ADRCLoop, w_rad_s: np.ndarray, *, at: str = "u0", operator=None,
              plant_ts_s: float | None = None) -> np.ndarray:
    """The loop gain only: at u0 (``(kp Z_1 + sum kd_i D_i)/U0``, the paper's ``G_ifo``/``G_io``)
    or at the plant input u (``-U/V``).

    operator: ``None`` (continuous) or an operator with ``.at(w)`` (e.g. :class:`DiscreteOperator`;
    its own grid is ignored); plant_ts_s: use the ZOH plant with that sample time.

    Parameters
    ----------
    loop : ADRCLoop
        The loop.
    w_rad_s : ndarray
        Frequencies (rad/s).
    at : {"u0", "u"}
        Where the loop is broken.
    operator : Operator, optional
        ``op(r)`` for ``s^r`` (default continuous ``(jw)^r``), e.g. a :class:`DiscreteOperator`.
    plant_ts_s : float, optional
        Use the ZOH plant with this sample time (s).

    Returns
    -------
    ndarray, complex
        The loop gain on ``w_rad_s``.
    """
    w = np.atleast_1d(np.asarray(w_rad_s, dtype=float))
    op = ContinuousOperator(w) if operator is None else operator.at(w)
    g = plant_freqresp(loop, w, plant_ts_s)
    if at == "u0":
        sol = solve_loop(loop, w, mode="u0", operator=op, plant_frd=g)
        return sum(coef * sol.x[:, col, 2] for col, coef in _feedback_terms(loop, op, sol.index))
    if at == "u":
        return -solve_loop(loop, w, mode="u", operator=op, plant_frd=g).transfer("u", "v")
    raise ValueError(f"at={at!r} is not allowed: choose 'u0' or 'u'")


def model_error(loop: ADRCLoop, w_rad_s: np.ndarray, *, operator=None,
                plant_ts_s: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(P, Delta_o)`` only (one solve): ``P = Y/U0`` and ``Delta_o = 1 - (jw)^order P`` (``eq_43``).

    Parameters
    ----------
    loop : ADRCLoop
        The loop.
    w_rad_s : ndarray
        Frequencies (rad/s).
    operator : Operator, optional
        ``op(r)`` for ``s^r`` (default continuous ``(jw)^r``), e.g. a :class:`DiscreteOperator`.
    plant_ts_s : float, optional
        Use the ZOH plant with this sample time (s).

    Returns
    -------
    (P, Delta_o) : tuple of ndarray, complex
    """
    w = np.atleast_1d(np.asarray(w_rad_s, dtype=float))
    op = ContinuousOperator(w) if operator is None else operator.at(w)
    sol = solve_loop(loop, w, mode="u0", operator=op, plant_frd=plant_freqresp(loop, w, plant_ts_s))
    return sol.transfer("y", "v"), sol.transfer("w", "v")

"""ADRC control laws on the IO/FO/IFO-ESO, composed with the observer into one state space.

Continuous laws (z from the ESO of ``ifoadrc_core.observers``, ``b0`` its nominal gain):

    IFO-ADRC (``eq_8_``):   u = (u0 - q_hat - f_hat) / b0,  f_hat = z_{n+1}
    FO-, IO-ADRC:           u = (u0 - f_hat) / b0
    u0 (``eq_12``, FO/IFO): kp (r - z1) + sum_{j=1}^{m-2} kd_j (r^(j) - z1^(j)) + r^(n gamma)
    u0 (``eq_13``, IO):     kp (r - z1) + sum_{j=1}^{m-1} kd_j (r^(j) - z1^(j)) + r^(m)

The IO PD of Section V, ``C_pd(s) = K_ip (1 + K_id s)`` acting on ``r - z1``, is ``kp = K_ip``,
``kd = (K_ip K_id,)`` (:func:`pd_gains`). Derivatives ``z1^(j)``: the integer differentiator of the
fractional module (``s^j``, BDF2 by default: exact for quadratics, 0.18 dB / < 0.5 deg at 2000 rad/s,
8 kHz) applied to the samples of z1; IO also offers ``derivative="observer"`` (Gao's ``z_{j+1}``).
(The derivative of the ZOH observer's z1 at the sample instant, ``z2 + beta_1 (y_k - z1)``, is not
used: its one-sample innovation biases it by ``beta_1 ts`` = 26 % at omega_o = 700 rad/s, 8 kHz.)
Reference derivatives are feed-forward inputs ``dr = (r^(1), ..., r^(p), r^(top))`` of
:meth:`ADRCController.step` (zero when not given).
"""
from __future__ import annotations

import math
from collections import deque
from typing import Any, Sequence

import numpy as np

from ..observers import LinearNetwork, add_eso, integer_ss
from ..observers import Structured
from ..statespace import SS
from ._adrc_config import ADRCConfig
from ._kernels import CompiledKernel, outputs_function
from ._reference import make_reference_kernel  # only for engine != "compiled" (tests, bench baseline)

__all__ = ["ADRCController", "controller_network"]

# ----------------------------------------------------------------------------------------------
# the composed state space


def _dr_names(cfg: ADRCConfig) -> list[str]:
    return [f"dr{j}" for j in range(1, cfg.n_derivatives + 1)] + ["dr_top"]


def controller_network(cfg: ADRCConfig, closed: bool) -> tuple[LinearNetwork, list[dict[str, float]]]:
    """Block diagram of the controller and its outputs ``[u_cmd, z_1..z_{n+1}, q_hat, u0]``.

    ``closed=False``: external inputs ``[r, y, u, dr...]`` (u = the applied input fed to the ESO);
    ``closed=True``: inputs ``[r, y, dr...]`` and the ESO is fed the command itself (unsaturated).

    Parameters
    ----------
    cfg : ADRCConfig
        The controller.
    closed : bool
        Feed the ESO the command (True) or an external applied u (False).

    Returns
    -------
    (LinearNetwork, list of dict)
        The diagram and the output expressions ``[u_cmd, z_1..z_{n+1}, q_hat, u0]``.
    """
    e = cfg.eso
    drn = _dr_names(cfg)
    net = LinearNetwork(("r", "y") + (() if closed else ("u",)) + tuple(drn))
    names = add_eso(net, e, u="u", y="y")
    z = names["z"]
    p = cfg.n_derivatives
    if cfg.derivative == "observer":
        d = [z[j] for j in range(1, p + 1)]
    else:
        d = []
        for j in range(1, p + 1):
            net.add(f"diff{j}", integer_ss(e, j), [{z[0]: 1.0}], [f"dz1_{j}"])
            d.append(f"dz1_{j}")
    u0: dict[str, float] = {"r": cfg.kp, z[0]: -cfg.kp, "dr_top": 1.0}
    for j, kd in enumerate(cfg.kd, start=1):
        u0[f"dr{j}"] = u0.get(f"dr{j}", 0.0) + kd
        u0[d[j - 1]] = u0.get(d[j - 1], 0.0) - kd
    q = {"q_gamma": 1.0, "q_chi": -1.0} if names["q"] else {}
    law = {k: v / e.b0 for k, v in u0.items()}
    law[z[-1]] = law.get(z[-1], 0.0) - 1.0 / e.b0
    for k, v in q.items():
        law[k] = law.get(k, 0.0) - v / e.b0
    if closed:
        net.add("law", (np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.eye(1)), [law], ["u"])
        ucmd: dict[str, float] = {"u": 1.0}
    else:
        ucmd = law
    return net, [ucmd] + [{s: 1.0} for s in z] + [q, u0]


class _Realization:
    """Composed matrices of one configuration (open network for the update, closed for u)."""

    def __init__(self, cfg: ADRCConfig) -> None:
        self.cfg = cfg
        net_o, outs_o = controller_network(cfg, closed=False)
        net_c, outs_c = controller_network(cfg, closed=True)
        self.open: Structured = net_o.structured(outs_o)
        self.closed: Structured = net_c.structured(outs_c[:1])
        self.A, self.B, self.C, self.D = self.open.compose()  # inputs [r, y, u, dr...]
        Ac, Bc, Cc, Dc = self.closed.compose()  # inputs [r, y, dr...]
        self.c_u, self.d_u = Cc[0], Dc[0]  # u_cmd = c_u x + d_u [r, y, dr...]
        self.linear = (Ac, Bc[:, :2], Cc[:1], Dc[:1, :2])
        self.linear_ff = (Ac, Bc, Cc[:1], Dc[:1])
        self.K = self.A.shape[0]
        self.n_dr = cfg.n_derivatives + 1
        # rows [z_1..z_{n+1}, q_hat, u0] of [C, D] with columns in the order of the kernels' record of
        # the last sample, [x, u, r, y, dr] (see _kernels), so ``estimates`` is one product
        D = self.D[1:]
        self.est = np.ascontiguousarray(np.hstack([self.C[1:], D[:, 2:3], D[:, 0:2], D[:, 3:]]))

    def equilibrium(self, r: float, y: float, u: float) -> np.ndarray:
        """Least-squares (minimum-norm) x with x = A x + B [r, y, u, 0...]."""
        e = np.zeros(self.B.shape[1])
        e[:3] = (r, y, u)
        x, *_ = np.linalg.lstsq(np.eye(self.K) - self.A, self.B @ e, rcond=None)
        return x


_REALIZATIONS: dict[ADRCConfig, _Realization] = {}
#: configurations whose realization is kept (a sweep meets the same controller with many plants)
REALIZATION_CACHE_SIZE = 256


def realization_of(cfg: ADRCConfig) -> _Realization:
    """The composed realization of ``cfg``, shared by equal configurations (read-only arrays;
    the oldest of :data:`REALIZATION_CACHE_SIZE` kept is dropped first)."""
    try:
        real = _REALIZATIONS.get(cfg)
    except TypeError:  # a configuration with unhashable options: no sharing
        return _Realization(cfg)
    if real is None:
        real = _Realization(cfg)
        for v in vars(real).values():
            if isinstance(v, np.ndarray):
                v.setflags(write=False)
            elif isinstance(v, tuple):
                for m in v:
                    if isinstance(m, np.ndarray):
                        m.setflags(write=False)
        if len(_REALIZATIONS) >= REALIZATION_CACHE_SIZE:
            del _REALIZATIONS[next(iter(_REALIZATIONS))]
        _REALIZATIONS[cfg] = real
    return real


# ----------------------------------------------------------------------------------------------
# the controller


class ADRCController:
    """IO/FO/IFO-ADRC, one sample per :meth:`step` (see the module docstring for the laws).

    A sample: ``u_cmd = c x + d [r, y]`` (the closed-loop command, an explicit function of the state
    and the current r, y), ``u = clip(u_cmd + fade, u_min, u_max)``, then the state advances with
    the *applied* u: ``x <- A x + B [r, y, u]`` (the observer sees the limited input: anti-windup).

    ``reconfigure(**changes)`` takes effect at the next :meth:`step`. The new controller's state is
    the old one if the observer and filters are unchanged (gains of u0, limits), else the recorded
    ``warm_start_samples`` of (r, y, u) replayed through the new controller (its ESO then holds the
    estimates it would have from the same plant data). That step outputs exactly what the old
    controller would have; the difference delta to the new controller fades as
    ``delta exp(-t/bumpless_tau_s)``, so the switch adds at most ``|delta| (1 - exp(-ts/tau)) <=
    |delta| ts/tau`` to any sample-to-sample change of u.
    """

    def __init__(self, config: ADRCConfig, engine: str = "compiled") -> None:
        self._engine = engine
        self._pending: tuple[ADRCConfig, _Realization] | None = None
        self._pending_output = None
        self._set_config(config, realization_of(config), deque())
        self.reset()

    # ------------------------------------------------------------------ setup
    def _set_config(self, cfg: ADRCConfig, real: _Realization, hist: deque) -> None:
        self.config = cfg
        self._real = real
        self._K = real.K
        h = deque(hist, maxlen=cfg.warm_start_samples) if cfg.warm_start_samples else None
        decay = math.exp(-cfg.ts_s / cfg.bumpless_tau_s)
        if self._engine == "compiled":
            self._kernel = CompiledKernel(real.A, real.B, real.c_u, real.d_u, decay, cfg.u_min, cfg.u_max,
                                          cfg.warm_start_samples, () if h is None else h)
        else:
            self._kernel = make_reference_kernel(real.A, real.B, real.c_u, real.d_u, decay, cfg.u_min, cfg.u_max, h,
                                                 self._engine)
        # the compiled sample adrc_step(buf, r, y) and its one array (None: a reference kernel)
        self._buf = getattr(self._kernel, "buf", None)
        self._fast = getattr(self._kernel, "step_fn", None)

    @property
    def engine(self) -> str:
        """Per-sample kernel: ``"compiled"`` (numba, ``_kernels``), or the pure-Python reference
        ``"python"`` / ``"numpy"`` (test oracle and benchmark baseline, ``_reference``)."""
        if self._fast is not None:
            return "compiled"
        return "python" if hasattr(self._kernel, "lastv") else "numpy"

    def reset(self) -> None:
        """Controller at rest: all filter states zero, no pending reconfiguration, empty history."""
        self._kernel.reset()
        self._kernel.clear_history()
        self._hist_complete = True  # the history reaches back to this reset
        self._pending = None
        self._pending_output: tuple | None = None

    # ------------------------------------------------------------------ the sample
    def step(self, r: float, y: float, dr: Sequence[float] | None = None) -> float:
        """One sample: ``u = clip(u_cmd + fade)``, then the state update with that u.

        Parameters
        ----------
        r : float
            Reference (units of y).
        y : float
            Measurement (units of y).
        dr : sequence of float, optional
            Reference derivatives ``(r^(1), ..., r^(p), r^(top))``; zeros if not given.

        Returns
        -------
        float
            The applied (limited) command u.

        Notes
        -----
        The common sample (no ``dr``, nothing pending) is one call of the compiled
        ``_kernels.adrc_step`` on the kernel's array.
        """
        if dr is None and self._pending is None and self._fast is not None:
            return self._fast(self._buf, r, y)
        if self._pending is not None:
            dr = self._switch(r, y, dr)
        return self._kernel.step(r, y, dr)

    def output(self, r: float, y: float, dr: Sequence[float] | None = None) -> float:
        """The command of this sample, ``clip(u_cmd + fade)``, without advancing the state.

        Follow it with :meth:`update` and the input really applied (output/update split).

        Parameters
        ----------
        r, y : float
            Reference and measurement (units of y).
        dr : sequence of float, optional
            Reference derivatives (see :meth:`step`).

        Returns
        -------
        float
            The command u.
        """
        if self._pending is not None:
            dr = self._switch(r, y, dr)
        k = self._kernel
        u = min(max(k.command(k.state, r, y, k.check_dr(dr)) + k.p[0], k.p[2]), k.p[3])
        self._pending_output = (r, y, dr)
        return u

    def update(self, u_applied: float) -> None:
        """Advance one sample with the input really applied; the ESO is fed ``u_applied``.

        Parameters
        ----------
        u_applied : float
            The input the plant received (after limits elsewhere). The r, y (and dr) are those
            of the preceding :meth:`output` call.

        Raises
        ------
        ValueError
            If :meth:`output` was not called first in this sample.
        """
        if self._pending_output is None:
            raise ValueError("update() is out of order: call output(r, y) first in this sample")
        r, y, dr = self._pending_output
        self._pending_output = None
        self._kernel.general(r, y, dr, u_applied)

    # ------------------------------------------------------------------ state
    @property
    def state(self) -> np.ndarray:
        """State x_k of the next sample (copy), in the coordinates of :meth:`realization`."""
        return self._kernel.state

    @state.setter
    def state(self, x: np.ndarray) -> None:
        x = np.asarray(x, dtype=float).ravel()
        if x.size != self._K or not np.all(np.isfinite(x)):
            raise ValueError(f"state of size {x.size} is out of range: expected {self._K} finite values")
        self._kernel.set_state(x)

    @property
    def estimates(self) -> dict[str, Any]:
        """Signals of the last sample: ``z`` (z_1..z_{n+1}), ``f_hat`` (= z_{n+1}), ``q_hat``
        (IFO; 0 otherwise), ``u0`` and ``u`` (applied)."""
        out = self._observer_outputs()
        z = out[:-2]
        return {"z": z, "f_hat": z.item(-1), "q_hat": out.item(-2), "u0": out.item(-1),
                "u": float(self._kernel.record()[self._K])}

    def signals(self) -> tuple[float, float, float, float]:
        """The logged signals of the last sample (without building the dict of :attr:`estimates`).

        Returns
        -------
        (z_1, f_hat, q_hat, u0) : tuple of float
        """
        out = self._observer_outputs().tolist()
        return out[0], out[-3], out[-2], out[-1]

    def _observer_outputs(self) -> np.ndarray:
        """``[z_1..z_{n+1}, q_hat, u0]`` of the last sample: one product over the kernel's record
        ``[x, u, r, y, dr]`` (read in place, no copy); with the compiled kernel the compiled
        ``_kernels.observer_outputs`` (the sums the compiled engine loop logs, same bits)."""
        est = self._real.est
        if self._fast is not None:
            out = np.empty(est.shape[0])
            outputs_function()(est, self._kernel.record(), out)
            return out
        return est.dot(np.asarray(self._kernel.record(), dtype=float))

    def realization(self) -> SS:
        """The realization of the update.

        Returns
        -------
        SS
            ``(A, B, C, D)`` with inputs ``[r, y, u_applied, dr...]`` and outputs
            ``[u_cmd, z_1..z_{n+1}, q_hat, u0]`` (copies).
        """
        r = self._real
        return r.A.copy(), r.B.copy(), r.C.copy(), r.D.copy()

    def linear_realization(self, feedforward: bool = False) -> SS:
        """Discrete ``(A, B, C, D)`` from ``[r, y]`` to u without limits (u fed back to the ESO).

        ``feedforward=True`` appends the reference-derivative inputs ``dr`` (``r^(1)..r^(p)``,
        ``r^(top)``); ``r^(top)`` enters u0 with gain 1, so with ``kp = 0`` and ``kd = 0`` it is the
        loop input u0 itself (the paper's ``Y/U0`` analyses, ``eq_57_``, ``eq_60``).

        Parameters
        ----------
        feedforward : bool
            Append the reference-derivative inputs.

        Returns
        -------
        SS
            Inputs ``[r, y]`` (``[r, y, dr...]``), output u (copies).
        """
        if feedforward:
            return tuple(m.copy() for m in self._real.linear_ff)  # type: ignore[return-value]
        return tuple(m.copy() for m in self._real.linear)  # type: ignore[return-value]

    # ------------------------------------------------------------------ copies
    def __getstate__(self) -> dict:
        # the per-sample closures are rebuilt from the configuration; only evolving values travel
        return {"config": self.config, "engine": self._engine, "kernel": self._kernel.snapshot(),
                "hist_complete": self._hist_complete,
                "pending": None if self._pending is None else self._pending[0]}

    def __setstate__(self, st: dict) -> None:
        self._engine = st["engine"]
        self._pending = None
        self._pending_output = None
        self._set_config(st["config"], realization_of(st["config"]), deque())
        self._kernel.restore(st["kernel"])
        self._hist_complete = st["hist_complete"]
        if st["pending"] is not None:
            self._pending = (st["pending"], realization_of(st["pending"]))

    # ------------------------------------------------------------------ reconfiguration
    def reconfigure(self, **changes: Any) -> None:
        """Change parameters (observer or controller fields, see :meth:`ADRCConfig.replace`) at the
        next step boundary without a bump. Invalid changes raise ``ValueError`` here and leave the
        controller unchanged."""
        base = self._pending[0] if self._pending is not None else self.config
        new = base.replace(**changes)
        if new.ts_s != self.config.ts_s:
            raise ValueError(f"ts_s={new.ts_s!r} is out of range: the sampling period cannot change at run time "
                             f"(it is {self.config.ts_s!r} s)")
        self._pending = (new, realization_of(new))

    def _switch(self, r: float, y: float, dr: Sequence[float] | None) -> np.ndarray | None:
        new_cfg, real = self._pending  # type: ignore[misc]
        self._pending = None
        k = self._kernel
        drv = k.check_dr(dr)  # type: ignore[union-attr]
        x_old = k.state
        u_old = k.command(x_old, r, y, drv) + k.p[0]
        hist = k.history()
        complete = self._hist_complete and (not k.hist_cap or len(hist) < k.hist_cap)
        old = self._real
        if real.A.shape == old.A.shape and np.array_equal(real.A, old.A) and np.array_equal(real.B, old.B):
            x = x_old  # same observer and filters (e.g. only kp, kd or limits changed): keep the state
        elif len(hist):
            # replay the record through the new controller: from rest if it reaches back to the
            # reset, else from the new controller's equilibrium for the oldest recorded inputs
            x = np.zeros(real.K) if complete else real.equilibrium(*hist[0])
            A, Bm = real.A, real.B[:, :3]
            for e in hist:
                x = A @ x + Bm @ np.asarray(e)
        else:
            x = real.equilibrium(r, y, k.last()[1])
        self._set_config(new_cfg, real, hist)
        cap = self._kernel.hist_cap
        self._hist_complete = complete and (not cap or len(hist) <= cap)
        self._kernel.set_state(x)
        drn = np.zeros(real.n_dr)
        drn[-1] = drv[-1]
        p = min(real.n_dr, drv.size) - 1
        drn[:p] = drv[:p]
        self._kernel.p[0] = u_old - self._kernel.command(x, r, y, drn)
        return None if dr is None else drn

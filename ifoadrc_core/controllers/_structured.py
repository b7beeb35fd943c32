"""The ADRC sample in the structured form of the paper (numba; one packed array per controller).

The dense kernel (``_kernels``) steps the composed realization ``x <- A x + B e`` (O(K^2) per sample,
K = 45 states for the Section V IFO-ADRC). This kernel steps the block diagram itself: every operator
of the observer is its own second-order-section cascade (:func:`fractional._filter.cascade_step_lanes`,
the cascade of the ``FractionalFilter`` factors of ``observers.eso_block_filters``), and the
observer, the law and their wiring are written as the equations (O(K) per sample). A sample:

1. ``f_j``: the output every block gives for a zero input this sample (its free response, left by
   the previous sample's filter update; the IO-ESO's ZOH state ``z`` itself; zero at rest).
2. The outputs ``w = [z_1 .. z_{n+1}, (q_gamma, q_chi parts), dz1_j]`` of this sample. Each filter
   passes ``D_j v_j`` of its current input (IRID's h[0]), so the equations are implicit in the
   sample; their solution, linear in the inputs, is precomputed once (``Structured.output_gains``):
   ``w = G f + H [r, y, u, dr]``; the column of u is ``g_u``.
3. The command, the law of ``eq_8_`` with ``u0`` of ``eq_12`` / ``eq_13`` (:func:`adrc_law`), in which
   the observer is fed that same command: ``u = law(w_free) / (1 - law(g_u))`` with
   ``w_free = G f + H [r, y, 0, dr]``; then the bumpless fade and the limits.
4. ``w = w_free + g_u u`` with the applied u, then the input of every block by the observer's
   equations (:func:`eso_inputs`: ``eq_10`` / ``eq_56_`` / ``eq:IO-ESO2`` row by row), then every
   filter advances with its input (the IO-ESO: ``z <- Phi z + Gamma_u u + Gamma_y y``), leaving the
   next sample's ``f``.

The filters step the states of the composed realization (the same coordinates, another order of
operations), so the traces equal the dense kernel's to rounding (the bound and its derivation:
``test/core/test_kernels.py``, ``structured_terms``). Used by the compiled batch
(``simulation._compiled_batch``); the single-controller path keeps the dense kernel, which the ROS
nodes and the in-process engine share bit for bit.
"""
from __future__ import annotations

import numpy as np

from .._jit import jit, python
from ..fractional import FractionalFilter
from ..fractional._filter import _HEADER as _FILTER_HEADER, cascade_step_lanes
from ..observers._eso import _zoh_io, eso_block_filters, integer_filter
from ._adrc_config import ADRCConfig

__all__ = ["pack_structured", "structured_blocks", "structured_sample", "group_key", "adrc_law", "eso_inputs",
           "HEADER", "IO", "FO", "IFO"]

IO, FO, IFO = 0, 1, 2
_KINDS = {"io": IO, "fo": FO, "ifo": IFO}
#: Header of the packed array (indices below); the arrays follow at the offsets it holds.
(_KIND, _N, _P, _DOBS, _NCHI, _NW, _NDR, _FADE, _DECAY, _LO, _HI, _B0, _KP, _LOOP, _OBETA, _OKD, _OG, _OH, _OBLK,
 _OESO, _OSCR) = range(21)
HEADER = 21


@jit
def adrc_law(C, ow, r, dr, has_dr, u):
    """``u = (u0 - q_hat - f_hat) / b0`` (``eq_8_``; FO/IO without ``q_hat``) of every controller
    (column) of ``C`` from the outputs ``w_i = C[ow + i, l]`` of the sample, into ``u[l]``.

    ``u0 = kp (r - z_1) + sum_j kd_j (r^(j) - d_j) + r^(top)`` (``eq_12`` / ``eq_13``), ``d_j`` the
    j-th derivative of z_1 (``dz1_j``, or the IO-ESO's ``z_{j+1}`` with ``derivative="observer"``),
    ``f_hat = z_{n+1}``, ``q_hat = q_gamma - q_chi`` (IFO).
    """
    L = u.shape[0]
    n = int(C[_N, 0])
    p = int(C[_P, 0])
    nw = int(C[_NW, 0])
    okd = int(C[_OKD, 0])
    od = ow + 1 if C[_DOBS, 0] != 0.0 else ow + nw - p  # row of d_1
    oq = ow + n + 1 + int(C[_NCHI, 0])  # row of q_chi (IFO)
    ifo = C[_KIND, 0] == IFO
    top = dr[p] if has_dr else 0.0
    for lane in range(L):
        u0 = C[_KP, lane] * (r - C[ow, lane])
        for j in range(p):
            r_j = dr[j] if has_dr else 0.0
            u0 += C[okd + j, lane] * (r_j - C[od + j, lane])
        u0 += top
        f_hat = C[ow + n, lane]
        q_hat = C[ow + n + 1, lane] - C[oq, lane] if ifo else 0.0
        u[lane] = (u0 - q_hat - f_hat) / C[_B0, lane]


@jit
def eso_inputs(C, ow, y, u, ov):
    """The input ``v_j = C[ov + j, l]`` of every block from the outputs ``w_i = C[ow + i, l]`` of
    this sample, every controller l (``e = y - z_1``).

    FO/IFO-ESO (``eq_56_`` / ``eq_10``), row i the filter ``1/s^gamma`` driven by
    ``z_{i+1} + beta_i e`` (i < n), ``z_{n+1} + b0 u + [IFO] q_hat + beta_n e`` (i = n),
    ``beta_{n+1} e`` (i = n + 1); IFO: ``s^gamma`` and ``s^chi`` driven by ``z_n``
    (``s^chi`` as its fractional part followed by its integer part); the differentiators of the
    law driven by ``z_1``. IO-ESO (``eq:IO-ESO2``): its ZOH update takes ``u, y`` directly.
    """
    L = y.shape[0]
    n = int(C[_N, 0])
    p = int(C[_P, 0])
    nw = int(C[_NW, 0])
    ob = int(C[_OBETA, 0])
    kind = C[_KIND, 0]
    oq = ow + n + 1 + int(C[_NCHI, 0])  # row of q_chi (IFO)
    if kind != IO:
        for i in range(n + 1):
            for lane in range(L):
                e = y[lane] - C[ow, lane]
                vi = C[ob + i, lane] * e
                if i < n:
                    vi += C[ow + i + 1, lane]
                if i == n - 1:
                    vi += C[_B0, lane] * u[lane]
                    if kind == IFO:
                        vi += C[ow + n + 1, lane] - C[oq, lane]
                C[ov + i, lane] = vi
        if kind == IFO:
            for lane in range(L):
                C[ov + n + 1, lane] = C[ow + n - 1, lane]
                C[ov + n + 2, lane] = C[ow + n - 1, lane]
            if C[_NCHI, 0] == 2.0:
                for lane in range(L):
                    C[ov + n + 3, lane] = C[ow + n + 2, lane]
    if C[_DOBS, 0] == 0.0:
        for j in range(p):
            for lane in range(L):
                C[ov + nw - p + j, lane] = C[ow, lane]


@jit
def structured_sample(C, r, y, dr, has_dr, u):
    """One sample (module docstring, steps 1-4) of the L controllers in the columns of ``C`` (the
    same structure: :func:`group_key`), measurements ``y[l]``, one reference r (``dr``: its
    derivatives ``(r^(1) .. r^(p), r^(top))`` if ``has_dr``); the applied commands into ``u[l]``.
    Every line is a loop over the controllers (contiguous: SIMD); the terms of ``G`` and ``H`` that
    are zero in every column (their zero pattern is part of :func:`group_key`) are skipped."""
    L = y.shape[0]
    nw = int(C[_NW, 0])
    ndr = int(C[_NDR, 0])
    ne = 3 + ndr
    og, oh, oblk, oeso, osc = int(C[_OG, 0]), int(C[_OH, 0]), int(C[_OBLK, 0]), int(C[_OESO, 0]), int(C[_OSCR, 0])
    of, ow, ov = osc, osc + nw, osc + 2 * nw  # scratch rows: free responses f, outputs w, block inputs v
    k_io = int(C[_N, 0]) + 1 if C[_KIND, 0] == IO else 0
    oz = oeso + k_io * k_io + 2 * k_io  # the IO-ESO's state z
    # 1. the free responses f are in their rows (step 4 of the previous sample)
    # 2. w_free = G f + H [r, y, 0, dr]
    for i in range(nw):
        oi = oh + i * ne
        for lane in range(L):
            C[ow + i, lane] = C[oi, lane] * r + C[oi + 1, lane] * y[lane]
        for j in range(nw):
            if C[og + i * nw + j, 0] != 0.0:
                for lane in range(L):
                    C[ow + i, lane] += C[og + i * nw + j, lane] * C[of + j, lane]
        if has_dr:
            for j in range(ndr):
                for lane in range(L):
                    C[ow + i, lane] += C[oi + 3 + j, lane] * dr[j]
    # 3. the command (the observer fed the command itself), fade, limits
    adrc_law(C, ow, r, dr, has_dr, u)
    for lane in range(L):
        ul = u[lane] * C[_LOOP, lane]
        fade = C[_FADE, lane]
        if fade != 0.0:
            ul += fade
            fade *= C[_DECAY, lane]
            C[_FADE, lane] = fade if (fade > 1e-300 or fade < -1e-300) else 0.0
        u[lane] = min(max(ul, C[_LO, lane]), C[_HI, lane])
    # 4. outputs with the applied u, block inputs, filter updates
    for i in range(nw):
        if C[oh + i * ne + 2, 0] != 0.0:
            for lane in range(L):
                C[ow + i, lane] += C[oh + i * ne + 2, lane] * u[lane]
    eso_inputs(C, ow, y, u, ov)
    for j in range(nw):
        o = int(C[oblk + j, 0])
        if o >= 0:
            cascade_step_lanes(C, o, C[ov + j], C[of + j])  # v_j in, the next f_j out
    if k_io:
        ophi, ogu, ogy = oeso, oeso + k_io * k_io, oeso + k_io * k_io + k_io
        for i in range(k_io):  # z_new = Phi z + Gamma_u u + Gamma_y y into f's rows (the next f_i = z_i)
            for lane in range(L):
                C[of + i, lane] = C[ogu + i, lane] * u[lane] + C[ogy + i, lane] * y[lane]
            for j in range(k_io):
                for lane in range(L):
                    C[of + i, lane] += C[ophi + i * k_io + j, lane] * C[oz + j, lane]
        for i in range(k_io):
            for lane in range(L):
                C[oz + i, lane] = C[of + i, lane]


def group_key(col: np.ndarray) -> tuple:
    """What the columns of one :func:`structured_sample` call must share: the packed size, the
    header's integers and offsets, every filter's coefficients (header, sections, FIR taps: the
    lanes read them from column 0, so the operators ``s^r`` must be the same; gains may differ) and
    the zero pattern of ``G`` and ``H``."""
    c = np.asarray(col)
    ints = tuple(c[[_KIND, _N, _P, _DOBS, _NCHI, _NW, _NDR, _OBETA, _OKD, _OG, _OH, _OBLK, _OESO, _OSCR]])
    nw, oblk = int(c[_NW]), int(c[_OBLK])
    filt = []
    for j in range(nw):
        o = int(c[oblk + j])
        if o >= 0:
            n_sec, m, n_state = int(c[o]), int(c[o + 1]), int(c[o + 3])
            ot = o + _FILTER_HEADER + 6 * n_sec + n_state
            filt.append((o,) + tuple(c[o:o + _FILTER_HEADER + 6 * n_sec]) + tuple(c[ot:ot + m]))
    og, oh, ne = int(c[_OG]), int(c[_OH]), 3 + int(c[_NDR])
    zeros = tuple(c[og:og + nw * nw] == 0.0) + tuple(c[oh:oh + nw * ne] == 0.0)
    return (c.size,) + ints + tuple(filt) + zeros


def _cascade(filters: tuple[FractionalFilter, ...], ts_s: float) -> FractionalFilter:
    """One cascade of the factors' sections: the block ``s^r`` as one filter, in the state
    coordinates of their series realization (``statespace.series``, the composed controller's): a
    factor's gain scales the numerator of the next factor's first section (a TDF-II section's states
    are linear in ``b x``, so they stay the series' states), the last factor's is the gain."""
    fir = [f.fir for f in filters if f.fir is not None]
    if len(fir) > 1 or (fir and filters[0].fir is None):
        raise ValueError("filters is out of range: only the first factor of a block may have an FIR part")
    parts, gain = [], 1.0
    for f in filters:
        sos = np.array(f.sos, dtype=float)
        if sos.shape[0]:
            sos[0, :3] *= gain
            gain = 1.0
        parts.append(sos)
        gain *= f.gain
    sos = np.vstack(parts) if parts else np.zeros((0, 6))
    r = float(sum(f.r for f in filters))
    return FractionalFilter(r=r, ts_s=ts_s, method="cascade", order=sos.shape[0], integer_order=0, sos=sos,
                            gain=gain, fir=fir[0] if fir else None)


def structured_blocks(cfg: ADRCConfig) -> tuple[list[FractionalFilter | None], int]:
    """The filters the structured kernel steps, one per block output ``w_j`` in the order of the
    composed controller's blocks (None: an output ``z_i`` of the IO-ESO, stepped as its ZOH update),
    and how many blocks realize ``s^chi`` (IFO: 1 or 2, else 0).

    Parameters
    ----------
    cfg : ADRCConfig

    Returns
    -------
    (list of FractionalFilter or None, int)
    """
    e = cfg.eso
    if e.kind == "io":
        blocks: list[FractionalFilter | None] = [None] * (e.n + 1)
        nchi = 0
    else:
        named = eso_block_filters(e)
        blocks = [_cascade(fs, e.ts_s) for _, fs in named]
        nchi = sum(1 for name, _ in named if name.startswith("s_chi"))
    if cfg.derivative != "observer":
        blocks += [_cascade((integer_filter(e, j),), e.ts_s) for j in range(1, cfg.n_derivatives + 1)]
    return blocks, nchi


def pack_structured(cfg: ADRCConfig, real) -> np.ndarray:
    """The packed array of :func:`structured_sample` for ``cfg`` (``real``: its ``_Realization``).

    Parameters
    ----------
    cfg : ADRCConfig
    real : the composed realization of ``cfg`` (``controllers._adrc.realization_of``); its open
        network supplies the solved output gains ``G, H`` and checks the blocks.

    Returns
    -------
    ndarray
        Controller at rest (zero state, no fade).
    """
    e = cfg.eso
    so = real.open
    nw = so.Cb.shape[0]
    p = cfg.n_derivatives
    ndr = p + 1
    dobs = cfg.derivative == "observer"
    blocks, nchi = structured_blocks(cfg)
    k_io = e.n + 1 if e.kind == "io" else 0
    if len(blocks) != nw or len(so.blocks) != (nw if e.kind != "io" else nw - k_io + 1):
        raise ValueError(f"controller {cfg!r}: the structured kernel's blocks do not match its block diagram")
    G, H = so.output_gains()
    beta = np.array(e.betas, dtype=float)
    kd = np.array(cfg.kd, dtype=float)
    # layout: header, beta, kd, G, H, block offsets, IO-ESO (Phi, Gamma_u, Gamma_y, z), scratch (f, w, v), filters
    sizes = [beta.size, kd.size, nw * nw, nw * (3 + ndr), nw, k_io * k_io + 3 * k_io, 3 * nw]
    offs = np.cumsum([HEADER] + sizes)
    ofilt = int(offs[-1])
    fbufs = [b._buf for b in blocks if b is not None]
    buf = np.zeros(ofilt + sum(fb.size for fb in fbufs))
    obeta, okd, og, oh, oblk, oeso, osc = (int(o) for o in offs[:-1])
    buf[:HEADER] = (_KINDS[e.kind], e.n, p, float(dobs), nchi, nw, ndr, 0.0, 0.0, cfg.u_min, cfg.u_max, e.b0,
                    cfg.kp, 0.0, obeta, okd, og, oh, oblk, oeso, osc)
    buf[_DECAY] = np.exp(-cfg.ts_s / cfg.bumpless_tau_s)
    buf[obeta:obeta + beta.size] = beta
    buf[okd:okd + kd.size] = kd
    buf[og:og + nw * nw] = G.ravel()
    buf[oh:oh + H.size] = H.ravel()
    o = ofilt
    for j, b in enumerate(blocks):
        if b is None:
            buf[oblk + j] = -1.0
            continue
        A, _, _, D = so.blocks[j - (k_io - 1 if k_io else 0)]
        if b.state_dim != A.shape[0] or not np.isclose(_feedthrough(b), D[0, 0], rtol=1e-9, atol=0.0):
            raise ValueError(f"block {j} of {cfg!r}: its cascade does not match the block diagram's realization")
        buf[oblk + j] = o
        buf[o:o + b._buf.size] = b._buf
        o += b._buf.size
    if k_io:
        Phi, Gam, _, _ = _zoh_io(e)
        buf[oeso:oeso + k_io * k_io] = Phi.ravel()
        buf[oeso + k_io * k_io:oeso + k_io * k_io + k_io] = Gam[:, 0]
        buf[oeso + k_io * k_io + k_io:oeso + k_io * k_io + 2 * k_io] = Gam[:, 1]
    # the command's own loop through the observer: u = law(w_free) / (1 - law(g_u))
    g_u = H[:, 2].copy()
    col = buf[:, None].copy()
    col[osc + nw:osc + 2 * nw, 0] = g_u  # as the outputs w of a sample (scratch rows)
    loop = np.zeros(1)
    python(adrc_law)(col, osc + nw, 0.0, np.zeros(ndr), False, loop)  # homogeneous in w for r = dr = 0
    buf[_LOOP] = 1.0 / (1.0 - loop[0])
    return buf


def _feedthrough(f: FractionalFilter) -> float:
    """``H(z)`` at infinity: ``gain * w_0 * prod b0``."""
    d = f.gain * (f.fir[0] if f.fir is not None else 1.0)
    for sec in f.sos:
        d *= sec[0]
    return float(d)

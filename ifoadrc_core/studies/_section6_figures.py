"""Figures of the Section VI study (PNG, matplotlib Agg), named after the paper's labels."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from ._common import pyplot


def step_family(path: Path, curves: Sequence[tuple[str, np.ndarray, np.ndarray]], reference_rpm: float,
                title: str, current: Sequence[tuple[str, np.ndarray, np.ndarray]] = (),
                dashed: Sequence[tuple[str, np.ndarray, np.ndarray]] = ()) -> None:
    """Speed responses of several runs, with the reference and the ±2 % band.

    Parameters
    ----------
    path : Path
        PNG file.
    curves : sequence of (str, numpy.ndarray, numpy.ndarray)
        (label, t in s, speed feedback n_f in r/min).
    reference_rpm : float
        The step's final value, r/min.
    title : str
    current : sequence of (str, numpy.ndarray, numpy.ndarray)
        Optional lower panel: (label, t in s, q-axis current reference i_q* in A).
    dashed : sequence of (str, numpy.ndarray, numpy.ndarray)
        Further speed curves drawn dashed in the colours of ``curves`` (the continuous truth).
    """
    plt = pyplot()
    rows = 2 if current else 1
    fig, axes = plt.subplots(rows, 1, figsize=(7.5, 5.5 if rows == 2 else 4.0), sharex=True, squeeze=False)
    ax = axes[0, 0]
    t_end = max(float(t[-1]) for _, t, _ in curves)
    ax.plot([0, t_end], [reference_rpm] * 2, color="0.3", lw=0.8, ls="--", label="reference")
    ax.fill_between([0, t_end], 0.98 * reference_rpm, 1.02 * reference_rpm, color="0.85", lw=0, label="±2 %")
    for label, t, y in curves:
        ax.plot(t, y, lw=1.2, label=label)
    for i, (label, t, y) in enumerate(dashed):
        ax.plot(t, y, lw=1.0, ls="--", color=f"C{i}", label=label)
    n_labels = len(curves) + len(dashed)
    ax.set_ylabel("speed feedback n_f (r/min)")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7 if n_labels > 5 else 8, loc="lower right", ncol=2 if n_labels > 5 else 1)
    if current:
        ax2 = axes[1, 0]
        for label, t, i in current:
            ax2.plot(t, i, lw=0.9, label=label)
        ax2.set_ylabel("i_q* (A)")
        ax2.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fit_bode(path: Path, w: np.ndarray, measured: np.ndarray, fitted: np.ndarray, paper: np.ndarray,
             with_current_loop: np.ndarray | None = None) -> None:
    """Bode plot of the identified speed-loop plant against ``eq_45``.

    Parameters
    ----------
    path : Path
        PNG file.
    w : numpy.ndarray
        Frequencies, rad/s.
    measured, fitted, paper : numpy.ndarray
        Simulated response (ideal current loop), the second-order fit and ``eq_45``.
    with_current_loop : numpy.ndarray or None
        Simulated response with the PI current loop.
    """
    plt = pyplot()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.5, 6.0), sharex=True)
    for label, h, kw in (("simulated (ideal current loop)", measured, dict(ls="", marker="o", ms=4)),
                         ("fitted b/(s^2+a1 s+a0)", fitted, dict(lw=1.2)),
                         ("paper eq_45", paper, dict(lw=1.0, ls="--")),
                         ("simulated (PI current loop)", with_current_loop, dict(ls="", marker="x", ms=4))):
        if h is None:
            continue
        a1.semilogx(w, 20 * np.log10(np.abs(h)), label=label, **kw)
        a2.semilogx(w, np.degrees(np.unwrap(np.angle(h))), **kw)
    a1.set_ylabel("|G| (dB)")
    a2.set_ylabel("phase (deg)")
    a2.set_xlabel("w (rad/s)")
    a1.legend(fontsize=8)
    for a in (a1, a2):
        a.grid(True, which="both", alpha=0.3)
    a1.set_title("Speed-loop plant N_r/I_q* identified from the simulator vs eq_45")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)

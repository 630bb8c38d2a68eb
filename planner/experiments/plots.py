"""Figures (matplotlib, from the optional 'plots' extra): convergence curves and paths."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise SystemExit("plots need matplotlib: pip install -e '.[plots]' "
                         "(or pass --no-plots)") from exc
    return plt


def convergence_figure(curves: dict[str, np.ndarray], path: Path, title: str,
                       log: bool = False, shift: float = 0.0) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 4), dpi=110)
    for label, curve in curves.items():
        y = np.asarray(curve) + shift
        ax.plot(np.arange(1, len(y) + 1), np.maximum(y, 1e-300) if log else y, label=label)
    if log:
        ax.set_yscale("log")
    ax.set_xlabel("iteration")
    ax.set_ylabel("best value" + (" - f_min" if shift else ""))
    ax.set_title(title)
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def paths_figure(m: dict, paths: dict[str, np.ndarray], path: Path, title: str) -> None:
    plt = _pyplot()
    b = m["bounds"]
    fig, ax = plt.subplots(figsize=(5.5, 5.5), dpi=110)
    for o in m["obstacles"]:
        ax.add_patch(plt.Circle((o["x"], o["y"]), o["r"], color="#d9534f", alpha=0.6))
        if m.get("robot_radius"):
            ax.add_patch(plt.Circle((o["x"], o["y"]), o["r"] + m["robot_radius"], fill=False,
                                    ls="--", color="#d9534f", lw=0.6))
    for label, line in paths.items():
        ax.plot(line[:, 0], line[:, 1], label=label, lw=1.2)
    ax.plot(*m["start"], "o", color="green", label="start")
    ax.plot(*m["goal"], "*", color="purple", ms=10, label="goal")
    ax.set_xlim(b["x_min"], b["x_max"])
    ax.set_ylim(b["y_min"], b["y_max"])
    ax.set_aspect("equal")
    ax.set_title(title)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)

"""Learning curves in the manner of Fig. 3.5 from saved study folders (``benchmarks/cpg.py --out DIR``).

``python plugins/cpg_biped/benchmarks/curves.py OUT.png LABEL=DIR[:ALGORITHM] ...`` draws, per study, (top) the
accumulated reward per trial averaged over the runs (10-trial moving average, ± one standard deviation), and
(bottom) the share of runs that have reached success (no fall in 10 successive trials) by each trial. Our runs stop
at success, so a run's curve ends there: after it, the run's last 10-trial mean is carried forward in the top panel
(stated on the figure), not a simulated continuation.
"""

from __future__ import annotations

import os
import sys

import numpy as np


def load(folder: str, algorithm: str) -> list[tuple[np.ndarray, int]]:
    runs = []
    for f in sorted(os.listdir(folder)):
        if f.startswith(algorithm + "_seed") and f.endswith(".npz"):
            z = np.load(os.path.join(folder, f))
            runs.append((np.asarray(z["returns"], dtype=float), int(z["trials_to_success"])))
    return runs


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    horizon = 1000
    for spec in args[1:]:
        label, rest = spec.rsplit("=", 1)
        folder, _, algorithm = rest.partition(":")
        runs = load(folder, algorithm or "actor_critic")
        if not runs:
            continue
        mat = np.empty((len(runs), horizon))
        for i, (ret, _) in enumerate(runs):
            n = min(ret.size, horizon)
            mat[i, :n] = ret[:n]
            mat[i, n:] = ret[max(0, n - 10):n].mean() if n else 0.0
        k = np.ones(10) / 10
        smooth = np.array([np.convolve(r, k, mode="valid") for r in mat])
        t = np.arange(10, horizon + 1)
        m, s = smooth.mean(axis=0), smooth.std(axis=0)
        ax.plot(t, m, label=f"{label} ({len(runs)} runs)")
        ax.fill_between(t, m - s, m + s, alpha=0.2)
        done = np.array([d if d > 0 else np.inf for _, d in runs])
        trials = np.arange(1, horizon + 1)
        bx.step(trials, [(done <= n).mean() for n in trials], where="post", label=label)
    ax.set_ylabel("accumulated reward per trial")
    ax.set_title("10-trial moving average over runs; after success a run's last mean is carried", fontsize=8)
    ax.legend(fontsize=8)
    bx.set_xlabel("trial")
    bx.set_ylabel("share of runs succeeded")
    bx.axvline(181, ls=":", c="k", lw=0.8)
    bx.text(185, 0.05, "181 (dissertation, PG)", fontsize=7)
    bx.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args[0], dpi=120)
    print(args[0])
    return 0


if __name__ == "__main__":
    sys.exit(main())

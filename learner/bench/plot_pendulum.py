"""Learning curves and final returns of `learner pendulum` and `sb3_pendulum.py`, side by side.

    python3 learner/bench/plot_pendulum.py out/pendulum/burn.jsonl out/pendulum/sb3.jsonl \
        --out docs/media/ppo-pendulum.png

Prints each implementation's final return (mean over seeds, 95 % Student-t interval) and draws
the mean return of the last 100 training episodes against environment steps (each seed thin,
their mean thick), with the update's KL and explained variance below.
"""

import argparse
import json
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262}


def load(path):
    updates, finals = defaultdict(list), []
    for line in open(path):
        r = json.loads(line)
        if "final_return" in r:
            finals.append(r["final_return"])
        else:
            updates[r["seed"]].append(r)
    return r["implementation"], updates, np.array(finals)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("logs", nargs="+")
    ap.add_argument("--out", default="out/pendulum/ppo-pendulum.png")
    a = ap.parse_args()
    fig, (ax, ax_kl, ax_ev) = plt.subplots(3, 1, figsize=(8, 9), sharex=True,
                                           gridspec_kw={"height_ratios": [3, 1, 1]})
    for path, colour in zip(a.logs, ["tab:blue", "tab:orange", "tab:green"]):
        name, updates, finals = load(path)
        n = len(finals)
        half = T975.get(n - 1, 1.96) * finals.std(ddof=1) / np.sqrt(n) if n > 1 else 0.0
        label = f"{name}: final {finals.mean():.0f} [{finals.mean() - half:.0f}, {finals.mean() + half:.0f}]"
        print(f"{name}: {n} seeds, final return {finals.mean():.1f} "
              f"[{finals.mean() - half:.1f}, {finals.mean() + half:.1f}] (95 %, t), "
              f"per seed {', '.join(f'{f:.1f}' for f in finals)}")
        curves = []
        for seed, rows in sorted(updates.items()):
            t = [r["timesteps"] for r in rows]
            y = [r["ep_return_mean"] if r["ep_return_mean"] is not None else np.nan for r in rows]
            ax.plot(t, y, color=colour, alpha=0.25, linewidth=0.8)
            curves.append((t, y, [r["kl"] for r in rows], [r["explained_variance"] for r in rows]))
        k = min(len(c[0]) for c in curves)
        t = curves[0][0][:k]
        ax.plot(t, np.nanmean([c[1][:k] for c in curves], axis=0), color=colour, linewidth=2.2, label=label)
        ax_kl.plot(t, np.mean([c[2][:k] for c in curves], axis=0), color=colour, label=name)
        ax_ev.plot(t, np.mean([c[3][:k] for c in curves], axis=0), color=colour, label=name)
    ax.set_ylabel("return, last 100 episodes")
    ax.set_title("PPO on Pendulum-v1: same hyperparameters, network and steps")
    ax.legend(loc="lower right")
    ax.grid(alpha=0.3)
    ax_kl.set_ylabel("KL of the update")
    ax_kl.grid(alpha=0.3)
    ax_ev.set_ylabel("explained variance")
    ax_ev.set_ylim(-1, 1.05)
    ax_ev.set_xlabel("environment steps")
    ax_ev.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(a.out, dpi=110)
    print(f"plot: {a.out}")


if __name__ == "__main__":
    main()

"""Learning curves of a `learner train` run from its train.jsonl: valid return and contact on
received serves against samples (pooled over a window of updates), the update's KL, the rate it
used, and the critic's explained variance.

    pip install matplotlib   # optional; the tests never need it
    python3 learner/bench/plot_train.py out/train/RUN/train.jsonl --out docs/media/RUN.png \
        [--baseline 84.0 --baseline-label "planner (league eval)"]
"""

import argparse
import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def pooled(lines, key, window):
    out = []
    for i in range(len(lines)):
        g = lines[max(0, i - window + 1) : i + 1]
        n = sum(x["rallies"] for x in g)
        out.append(100.0 * sum(x[key] for x in g) / max(n, 1))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log")
    ap.add_argument("--out", required=True)
    ap.add_argument("--window", type=int, default=10, help="updates pooled per point")
    ap.add_argument("--baseline", type=float, help="a valid-return line to draw (%%)")
    ap.add_argument("--baseline-label", default="baseline")
    ap.add_argument("--title", default=None)
    a = ap.parse_args()
    lines = [json.loads(l) for l in open(a.log) if l.strip()]
    x = [l["env_steps"] for l in lines]
    fig, ax = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    ax[0].plot(x, pooled(lines, "valid_returns", a.window), label="valid return", color="tab:red")
    ax[0].plot(x, pooled(lines, "contacts", a.window), label="contact", color="tab:blue")
    if a.baseline is not None:
        ax[0].axhline(a.baseline, color="grey", ls="--", label=a.baseline_label)
    ax[0].set_ylabel(f"% of received serves\n({a.window} updates pooled)")
    ax[0].legend(loc="lower right")
    ax[1].semilogy(x, [l["kl"] for l in lines], label="KL at the end of the update")
    ax[1].semilogy(x, [l.get("kl_max", l["kl"]) for l in lines], label="largest epoch KL", alpha=0.5)
    ax[1].set_ylabel("KL")
    ax[1].legend(loc="upper right")
    ax[2].semilogy(x, [l.get("lr_used", l["lr"]) for l in lines])
    ax[2].set_ylabel("rate used")
    ax[3].plot(x, [l["explained_variance"] for l in lines])
    ax[3].set_ylabel("explained variance")
    ax[3].set_ylim(-1, 1)
    ax[3].set_xlabel("samples")
    if a.title:
        fig.suptitle(a.title)
    fig.tight_layout()
    fig.savefig(a.out, dpi=100)


if __name__ == "__main__":
    main()

"""Reference values for the Bradley-Terry fit in league/src/ratings.rs, computed with SciPy (not
with the crate's code).

The league: player 0 is the anchor (1000); 1 and 2 trade wins with it and each other; 3 never
wins (a tracker that loses every game); 4 beats only 3 and loses to the others; 5 never loses;
6 and 7 play only each other, never anyone linked to the anchor.

- `elo`: the maximum of the log-likelihood plus the prior (each player, the anchor included,
  `prior_games` virtual wins and losses against a virtual player of strength 1), over every
  log-strength, by scipy.optimize (L-BFGS-B); on the Elo scale, shifted to put the anchor at
  1000.
- `bounded`: for each player and side, whether the likelihood without the prior bounds the
  rating there. The profile likelihood with the player held 6000 Elo below or above the
  anchor (the others free in a box of +-12000) is compared with the supremum: within 0.01 of
  it means the data cannot tell the player from one infinitely far on that side (a bounded
  side costs at least (6000 / k) / 400 ln 10 nats along a chain of k games).
Run: python3 bt_reference.py > bt_values.json
"""
import json
import math

import numpy as np
from scipy import optimize

N = 8
ANCHOR = 0
PRIOR = 1.0
ELO = 400.0 / math.log(10.0)


def league():
    games = []
    games += [(0, 1)] * 6 + [(1, 0)] * 4
    games += [(0, 2)] * 3 + [(2, 0)] * 5
    games += [(1, 2)] * 4 + [(2, 1)] * 4
    games += [(0, 3)] * 7 + [(1, 3)] * 7 + [(2, 3)] * 6 + [(4, 3)] * 9
    games += [(0, 4)] * 5 + [(1, 4)] * 4 + [(2, 4)] * 6
    games += [(5, 0)] * 3 + [(5, 1)] * 2 + [(5, 4)] * 2
    games += [(6, 7)] * 3 + [(7, 6)] * 2
    return games


def loglik(theta, games, prior):
    ll = 0.0
    for w, l in games:
        ll -= np.logaddexp(0.0, theta[l] - theta[w])
    if prior:
        for t in theta:
            # A virtual win and a virtual loss against strength 1 (theta 0).
            ll -= PRIOR * (np.logaddexp(0.0, -t) + np.logaddexp(0.0, t))
    return ll


def fit(games, prior, fixed=None, box=12000.0 / ELO):
    fixed = dict(fixed or {})
    if not prior:
        # Without the prior only differences count: the anchor is the origin.
        fixed[ANCHOR] = 0.0
    free = [i for i in range(N) if i not in fixed]

    def full(x):
        theta = np.zeros(N)
        for i, v in fixed.items():
            theta[i] = v
        theta[free] = x
        return theta

    res = optimize.minimize(
        lambda x: -loglik(full(x), games, prior),
        np.zeros(len(free)),
        method="L-BFGS-B",
        bounds=[(-box, box)] * len(free),
        options={"ftol": 1e-15, "gtol": 1e-10, "maxiter": 100000},
    )
    return full(res.x), -res.fun


def main():
    games = league()
    theta, _ = fit(games, prior=True)
    elo = [1000.0 + ELO * (t - theta[ANCHOR]) for t in theta]
    _, sup = fit(games, prior=False)
    far = 6000.0 / ELO
    bounded = []
    for i in range(N):
        if i == ANCHOR:
            bounded.append([True, True])
            continue
        sides = []
        for sign in (-1.0, 1.0):
            _, ll = fit(games, prior=False, fixed={i: sign * far})
            sides.append(bool(ll < sup - 0.01))
        bounded.append(sides)
    print(json.dumps({
        "n": N,
        "anchor": ANCHOR,
        "prior_games": PRIOR,
        "games": games,
        "elo": elo,
        "bounded": bounded,
    }, indent=1))


main()

"""Reference values for league/src/stats.rs, computed with SciPy (not with the crate's code).

Wilson intervals: scipy.stats.binomtest(k, n).proportion_ci(0.95, method="wilson").
GSPRT log-likelihood ratios on game pairs: the multinomial log-likelihood of the observed pair
outcomes (counts of 0 taken as 1e-3, as fishtest does), maximised by scipy.optimize (SLSQP) under
each hypothesis' mean-score constraint (score = 1 / (1 + 10^(-elo / 400))), H1 minus H0.
Run: python3 eval_reference.py > values.json
"""
import json
import math

import numpy as np
from scipy import optimize, stats

PAIR_SCORE = np.array([0.0, 0.25, 0.5, 0.75, 1.0])


def wilson(k, n):
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    return [ci.low, ci.high]


def max_loglik(counts, s):
    counts = np.asarray([c if c > 0 else 1e-3 for c in counts], dtype=float)
    idx = counts > 0
    c, a = counts[idx], PAIR_SCORE[idx]
    k = len(c)
    x0 = c / c.sum()
    cons = [
        {"type": "eq", "fun": lambda q: q.sum() - 1.0},
        {"type": "eq", "fun": lambda q: q @ a - s},
    ]
    res = optimize.minimize(
        lambda q: -(c * np.log(np.maximum(q, 1e-300))).sum(),
        x0,
        method="SLSQP",
        bounds=[(1e-12, 1.0)] * k,
        constraints=cons,
        options={"ftol": 1e-14, "maxiter": 1000},
    )
    assert res.success, res
    return -res.fun


def score(elo):
    return 1.0 / (1.0 + 10 ** (-elo / 400.0))


def llr(counts, elo0, elo1):
    return max_loglik(counts, score(elo1)) - max_loglik(counts, score(elo0))


out = {
    "wilson": [
        {"k": k, "n": n, "ci": wilson(k, n)}
        for k, n in [(0, 10), (1, 10), (5, 10), (9, 10), (10, 10), (457, 1000), (949, 1000), (3, 200)]
    ],
    "llr": [
        {"pairs": p, "elo0": e0, "elo1": e1, "llr": llr(p, e0, e1)}
        for p, e0, e1 in [
            ([10, 0, 20, 0, 30], 0.0, 10.0),
            ([40, 0, 100, 0, 60], 0.0, 20.0),
            ([60, 0, 100, 0, 40], 0.0, 20.0),
            ([5, 3, 20, 4, 8], -5.0, 15.0),
            ([120, 0, 260, 0, 180], 0.0, 30.0),
            ([0, 0, 0, 0, 35], 0.0, 50.0),
            ([12, 0, 3, 0, 0], 0.0, 50.0),
        ]
    ],
    "bounds": [math.log(0.05 / 0.95), math.log(0.95 / 0.05)],
}
print(json.dumps(out, indent=1))

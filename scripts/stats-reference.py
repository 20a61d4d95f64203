#!/usr/bin/env python3
"""Reference values for every test study/src/stats.rs offers, computed by
SciPy and statsmodels (independent implementations), written to
study/src/stats_reference.json; the unit test
`every_test_matches_its_scipy_or_statsmodels_reference` reads that file.

Regenerate (needs PyPI once):
    python3 -m venv /tmp/refvenv && /tmp/refvenv/bin/pip install scipy statsmodels
    /tmp/refvenv/bin/python scripts/stats-reference.py

The samples are drawn from a seeded generator and rounded to two decimals, so
the file is readable and the Rust side sees exactly the numbers SciPy saw.
"""
import json
import math
import pathlib

import numpy as np
import scipy
import statsmodels
import statsmodels.api as sm
from scipy import stats
from statsmodels.stats.multitest import multipletests
from statsmodels.stats.power import TTestPower
from statsmodels.stats.weightstats import ttost_ind

rng = np.random.default_rng(20261222)


def sample(n, mean, sd):
    return [round(float(v), 2) for v in rng.normal(mean, sd, n)]


cases = []


def case(test, inputs, expect, how):
    cases.append({"test": test, "inputs": inputs, "expect": expect, "how": how})


# Mean and 95% CI: t quantile times the standard error, at small and large n
# (n = 40 is past any table of quantiles).
for n in (4, 10, 40):
    xs = sample(n, 50.0, 7.0)
    a = np.array(xs)
    ci = float(stats.t.ppf(0.975, n - 1) * stats.sem(a))
    case("estimate", {"xs": xs}, {"mean": float(a.mean()), "ci": ci}, "scipy.stats.t.ppf(0.975, n-1) * scipy.stats.sem(xs)")

# Welch, with its one-sided and margin forms.
for na, nb, shift in ((15, 15, 1.5), (10, 25, -0.7)):
    a, b = sample(na, 20.0, 3.0), sample(nb, 20.0 + shift, 2.0)
    r = stats.ttest_ind(a, b, equal_var=False)
    greater = stats.ttest_ind(a, b, equal_var=False, alternative="greater").pvalue
    m = 1.0
    not_below = stats.ttest_ind(np.array(a) + m, b, equal_var=False, alternative="greater").pvalue
    equivalent = ttost_ind(a, b, -m, m, usevar="unequal")[0]
    case(
        "welch",
        {"a": a, "b": b, "margin": m},
        {"t": float(r.statistic), "df": float(r.df), "p": float(r.pvalue), "p_greater": float(greater),
         "p_not_below": float(not_below), "p_equivalent": float(equivalent)},
        "scipy.stats.ttest_ind(equal_var=False[, alternative='greater']) on a (and a + margin) and b; "
        "statsmodels ttost_ind(a, b, -margin, margin, usevar='unequal')[0]",
    )

# Paired on the same seeds: differences with spread.
for n in (10, 30):
    a = sample(n, 95.0, 3.0)
    b = [round(x - float(d), 2) for x, d in zip(a, rng.normal(1.2, 2.0, n))]
    r = stats.ttest_rel(a, b)
    less = stats.ttest_rel(a, b, alternative="less").pvalue
    case("paired", {"a": a, "b": b}, {"t": float(r.statistic), "df": float(r.df), "p": float(r.pvalue), "p_less": float(less)},
         "scipy.stats.ttest_rel(a, b[, alternative='less'])")

# One sample against a fixed value (a share against 50 %).
xs = sample(12, 0.57, 0.08)
r = stats.ttest_1samp(xs, 0.5)
case("one_sample", {"xs": xs, "mu": 0.5}, {"t": float(r.statistic), "df": float(r.df), "p": float(r.pvalue)},
     "scipy.stats.ttest_1samp(xs, mu)")

# Rank sum on counts per knowledge level: heavy ties, large and small samples.
for counts_a, counts_b in (([30, 120, 260, 190], [55, 160, 240, 145]), ([3, 5, 2], [6, 2, 1]), ([0, 0, 40], [1, 2, 37])):
    a = [lvl for lvl, c in enumerate(counts_a) for _ in range(c)]
    b = [lvl for lvl, c in enumerate(counts_b) for _ in range(c)]
    r = stats.mannwhitneyu(a, b, use_continuity=False, method="asymptotic", alternative="two-sided")
    na, nb = len(a), len(b)
    d = float(r.statistic) / (na * nb) - 0.5
    z = math.copysign(float(stats.norm.isf(r.pvalue / 2.0)), d) if d != 0 else 0.0
    case("rank_sum_counts", {"a": counts_a, "b": counts_b}, {"d": d, "z": z, "p": float(r.pvalue)},
         "scipy.stats.mannwhitneyu on the expanded samples (asymptotic, tie-corrected, no continuity correction); "
         "z = norm.isf(p/2) with the sign of U/(na nb) - 1/2")

# Spearman with ties, both directions.
x = [float(v) for v in (200, 200, 200, 400, 400, 400, 600, 600, 600, 800, 800, 800)]
y = [round(v + float(e), 1) for v, e in zip([0.1 * v for v in x], rng.normal(0, 25, len(x)))]
y[3] = y[4]  # a tie in y as well
rho = stats.spearmanr(x, y)
up = stats.spearmanr(x, y, alternative="greater").pvalue
down = stats.spearmanr(x, y, alternative="less").pvalue
case("spearman", {"x": x, "y": y}, {"rho": float(rho.statistic), "p_rising": float(up), "p_falling": float(down)},
     "scipy.stats.spearmanr(x, y, alternative='greater' | 'less') (t approximation, n-2 df)")

# Slope of a noisy line.
lr = stats.linregress(x, y)
case("slope_test", {"x": x, "y": y}, {"slope": float(lr.slope), "p": float(lr.pvalue)}, "scipy.stats.linregress(x, y)")

# Lack of fit: a line against one mean per x (statsmodels' nested-model F).
yc = [round(0.0005 * v * v + float(e), 1) for v, e in zip(x, rng.normal(0, 20, len(x)))]
for yy in (y, yc):
    X = sm.add_constant(np.array(x))
    line = sm.OLS(np.array(yy), X).fit()
    groups = sm.OLS(np.array(yy), np.array([[1.0 if xi == g else 0.0 for g in sorted(set(x))] for xi in x])).fit()
    f, p, _ = groups.compare_f_test(line)
    case("lack_of_fit", {"x": x, "y": yy}, {"f": float(f), "p": float(p)},
         "statsmodels OLS: the one-mean-per-x model against the line, compare_f_test")

# Holm over a family.
ps = [0.012, 0.2, 0.0031, 0.04, 0.0009, 0.5, 0.03]
case("holm", {"ps": ps}, {"adjusted": [float(v) for v in multipletests(ps, method="holm")[1]]},
     "statsmodels multipletests(ps, method='holm')")

# Trials for power: exact non-central t (statsmodels); stats.rs approximates
# the non-central t by a shifted central one, so it may ask for a trial more.
for effect, sd in ((0.5, 1.0), (2.0, 3.0), (1.0, 4.0)):
    n = TTestPower().solve_power(effect_size=effect / sd, alpha=0.05, power=0.8, alternative="larger")
    case("trials_for_power", {"effect": effect, "sd": sd, "alpha": 0.05, "power": 0.8}, {"trials": math.ceil(n)},
         "statsmodels TTestPower().solve_power(effect/sd, alpha, power, alternative='larger'), rounded up")

out = pathlib.Path(__file__).resolve().parent.parent / "study" / "src" / "stats_reference.json"
doc = {
    "generated_by": "scripts/stats-reference.py",
    "scipy": scipy.__version__,
    "statsmodels": statsmodels.__version__,
    "cases": cases,
}
# One case a line: readable in a diff.
head = json.dumps({k: v for k, v in doc.items() if k != "cases"})[:-1]
body = ",\n".join("  " + json.dumps(c) for c in cases)
out.write_text(head + ', "cases": [\n' + body + "\n]}\n")
print(f"{len(cases)} cases -> {out}")

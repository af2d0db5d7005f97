#!/usr/bin/env python3
"""Reference fixtures for the `stats` crate, from SciPy (and R's p.adjust rules, by hand).

    pip install scipy numpy
    python3 tools/reference/gen_stats_fixtures.py

Writes crates/stats/tests/fixtures/stats_reference.json: random groups (some rounded so that
ties occur, some of unequal size and spread) and SciPy's answers:
kruskal, mannwhitneyu(use_continuity=True, alternative="two-sided", method="asymptotic"),
ttest_ind(equal_var=False), fligner(center="median"), and Bonferroni / Holm corrections.
"""

import json
import os
from importlib import metadata

import numpy as np
from scipy import stats

OUT = os.path.join("crates", "stats", "tests", "fixtures", "stats_reference.json")


def holm(p):
    p = np.asarray(p)
    m = len(p)
    order = np.argsort(p, kind="stable")
    out = np.empty(m)
    running = 0.0
    for i, k in enumerate(order):
        running = max(running, min(1.0, (m - i) * p[k]))
        out[k] = running
    return out.tolist()


def main():
    rng = np.random.default_rng(20261214)
    cases = []
    for c in range(60):
        k = 2 + c % 3
        groups = []
        for g in range(k):
            n = int(rng.integers(5, 31))
            x = rng.normal(loc=0.3 * g * (c % 2), scale=1.0 + 0.5 * g, size=n)
            if c % 4 == 0:
                x = np.round(x, 1)  # ties
            groups.append([float(v) for v in x])
        case = {"groups": groups}
        h = stats.kruskal(*groups)
        case["kruskal"] = [float(h.statistic), float(h.pvalue)]
        f = stats.fligner(*groups, center="median")
        case["fligner"] = [float(f.statistic), float(f.pvalue)]
        mw = stats.mannwhitneyu(groups[0], groups[1], use_continuity=True, alternative="two-sided", method="asymptotic")
        case["wilcoxon"] = [float(mw.statistic), float(mw.pvalue)]
        t = stats.ttest_ind(groups[0], groups[1], equal_var=False)
        case["welch"] = [float(t.statistic), float(t.pvalue), float(t.df)]
        pw = []
        for i in range(k):
            for j in range(i + 1, k):
                pw.append(float(stats.mannwhitneyu(groups[i], groups[j], use_continuity=True, alternative="two-sided", method="asymptotic").pvalue))
        case["pairwise"] = pw
        case["bonferroni"] = [min(1.0, p * len(pw)) for p in pw]
        case["holm"] = holm(pw)
        cases.append(case)
    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    with open(OUT, "w") as fh:
        json.dump({"meta": {"generator": "tools/reference/gen_stats_fixtures.py", "scipy": metadata.version("scipy")}, "cases": cases}, fh)
        fh.write("\n")
    print(f"wrote {len(cases)} cases to {OUT}")


if __name__ == "__main__":
    main()

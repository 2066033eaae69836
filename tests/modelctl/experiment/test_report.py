"""The report's paired comparisons of a study file: the safety interventions are compared
like time (mean difference, paired t-test, Wilcoxon, sign test), checked against
scipy.stats on the same pairs."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from modelctl.experiment.report import build
from modelctl.experiment.study import Trial, append_trial
from modelctl.experiment.table import load_table


def test_the_interventions_get_a_paired_comparison(tmp_path):
    rng = np.random.default_rng(4)
    path = tmp_path / "s.csv"
    a = rng.integers(200, 500, 10)
    b = a - rng.integers(-40, 160, 10)
    for k in range(10):
        p = f"P{k:02d}"
        append_trial(path, Trial(p, "ppc", 1 + k % 2, 70.0 + k, 3, 0, 0, int(a[k])))
        append_trial(path, Trial(p, "ppc-fb", 2 - k % 2, 72.0 + k, 3, 0, 0, int(b[k])))
    report = build(load_table(path))
    (entry,) = [e for e in report["paired"] if e["measure"] == "safety_interventions"]
    d = (a - b).astype(float)
    assert entry["differences"] == pytest.approx(d.tolist())
    assert entry["mean_difference"] == pytest.approx(d.mean())
    assert entry["t_test_p"] == pytest.approx(stats.ttest_rel(a, b).pvalue)
    assert entry["wilcoxon"]["p"] == pytest.approx(stats.wilcoxon(a, b).pvalue)
    n_pos = int((d > 0).sum())
    sign = stats.binomtest(n_pos, int((d != 0).sum())).pvalue
    assert entry["sign_test_p"] == pytest.approx(sign)

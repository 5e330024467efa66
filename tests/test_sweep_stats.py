"""The Clopper-Pearson interval on every pass rate a sweep prints or reports, checked against
values computed by hand and against scipy.stats.beta."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from scipy.stats import beta

from dpctl.cli import main
from dpctl.sweep.stats import clopper_pearson, passed_text, rate_text


@pytest.mark.parametrize("n", [1, 7, 40, 1080])
def test_the_bounds_at_zero_and_all_are_the_closed_forms(n: int) -> None:
    # x = 0: P(0 of n pass | p) = (1 - p)^n = alpha/2 -> hi = 1 - 0.025^(1/n); x = n likewise
    lo, hi = clopper_pearson(0, n)
    assert lo == 0.0 and hi == pytest.approx(1 - 0.025 ** (1 / n), rel=1e-12)
    lo, hi = clopper_pearson(n, n)
    assert hi == 1.0 and lo == pytest.approx(0.025 ** (1 / n), rel=1e-12)


@pytest.mark.parametrize(("k", "n"), [(1, 2), (884, 1080), (3, 10), (599, 600)])
def test_the_bounds_are_the_beta_quantiles(k: int, n: int) -> None:
    lo, hi = clopper_pearson(k, n)
    assert lo == pytest.approx(beta.ppf(0.025, k, n - k + 1), rel=1e-10)
    assert hi == pytest.approx(beta.ppf(0.975, k + 1, n - k), rel=1e-10)
    # the defining property: the tail probabilities at the bounds are alpha/2
    assert beta.cdf(lo, k, n - k + 1) == pytest.approx(0.025, rel=1e-8)


def test_one_of_two_by_hand() -> None:
    # k = 1, n = 2: lo solves 1 - (1 - p)^2 = 0.025, hi solves p^2 = 0.975
    lo, hi = clopper_pearson(1, 2)
    assert lo == pytest.approx(1 - 0.975 ** 0.5, rel=1e-12)
    assert hi == pytest.approx(0.975 ** 0.5, rel=1e-12)


def test_the_printed_form() -> None:
    assert passed_text(884, 1080) == "884/1,080 scenarios passed (81.9 %, 95 % CI 79.4–84.1 %)"
    assert rate_text(0, 40) == "0.0 %, 95 % CI 0.0–8.8 %"  # 1 - 0.025^(1/40) = 0.0881
    with pytest.raises(ValueError):
        clopper_pearson(3, 2)


SWEEP = """\
sweep:
  name: ci
  base:
    current: {speed_mps: 0.1, direction_deg: 160}
    controller: {knows_current: false, vmax_mps: 0.1, r0_m: 0.15}
    initial: {x: -0.3, y: -0.2}
    simulation: {duration_s: 4, dt_s: 0.002}
    criteria: {enter_within_s: 3}
  vary:
    current.direction_deg: {values: [0, 90, 180, 270]}
    initial.x: {values: [-0.3, -4.0]}
"""


def test_the_sweep_summary_and_report_give_the_interval(tmp_path: Path, capsys) -> None:
    (tmp_path / "ci.yaml").write_text(SWEEP)
    out = tmp_path / "o"
    code = main(["sweep", str(tmp_path / "ci.yaml"), "--out", str(out), "--workers", "1"])
    text = capsys.readouterr().out
    assert code == 0
    import pyarrow.parquet as pq

    k = sum(pq.read_table(out / "results.parquet")["passed"].to_pylist())
    assert 0 < k < 8, text  # some rows pass, some do not
    lo, hi = clopper_pearson(k, 8)
    assert f"ci: {k}/8 scenarios passed ({100 * k / 8:.1f} %, 95 % CI {100 * lo:.1f}–" \
           f"{100 * hi:.1f} %)" in text
    assert "eps n/a" not in text and ("never entered B(0, r0) (eps limit 0.3 m)" in text
                                  or " m (limit 0.3 m)" in text)
    rep = tmp_path / "rep"
    assert main(["report", str(out), "--out", str(rep), "--format", "json,md"]) == 0
    summary = json.loads((rep / "report.json").read_text())
    assert summary["pass_rate_ci95"] == pytest.approx([lo, hi])
    for row in summary["per_axis"]:
        assert row["pass_rate_ci95"] == pytest.approx(list(clopper_pearson(row["passed"],
                                                                           row["rows"])))
    md = (rep / "report.md").read_text()
    assert passed_text(k, 8) in md and "pass rate (95 % CI)" in md
    assert f"| {rate_text(summary['per_axis'][0]['passed'], summary['per_axis'][0]['rows'])} |" \
        in md

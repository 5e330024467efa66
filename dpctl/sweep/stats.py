"""What a pass rate measured on a finite sample supports: the exact (Clopper-Pearson) binomial
confidence interval, and the one way every sweep output prints it."""

from __future__ import annotations

#: the confidence level of every interval dpctl prints
CONFIDENCE = 0.95


def clopper_pearson(passed: int, n: int, confidence: float = CONFIDENCE
                    ) -> tuple[float, float]:
    """The exact two-sided (Clopper & Pearson 1934) binomial interval of `passed` / `n`: beta
    quantiles (``scipy.special.betaincinv``), lo = 0 when none passed, hi = 1 when all did;
    (0, 1) when n is 0."""
    if not 0 <= passed <= n:
        raise ValueError(f"passed = {passed} is not between 0 and n = {n}")
    if n == 0:
        return 0.0, 1.0
    from scipy.special import betaincinv

    alpha = 1.0 - confidence
    lo = 0.0 if passed == 0 else float(betaincinv(passed, n - passed + 1, alpha / 2))
    hi = 1.0 if passed == n else float(betaincinv(passed + 1, n - passed, 1 - alpha / 2))
    return lo, hi


def _pct(v: float) -> str:
    return f"{100 * v:.1f}"


def rate_text(passed: int, n: int) -> str:
    """``81.9 %, 95 % CI 79.5–84.1 %``: a pass rate with its Clopper-Pearson interval."""
    if n == 0:
        return "no rows"
    lo, hi = clopper_pearson(passed, n)
    return (f"{_pct(passed / n)} %, {round(100 * CONFIDENCE)} % CI "
            f"{_pct(lo)}–{_pct(hi)} %")


def passed_text(passed: int, n: int, what: str = "scenarios") -> str:
    """``884/1,080 scenarios passed (81.9 %, 95 % CI 79.5–84.1 %)``."""
    return f"{passed:,}/{n:,} {what} passed ({rate_text(passed, n)})"

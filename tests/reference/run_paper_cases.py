"""Run the seven paper cases (docs/model.md, section 9) with the independent reference integrator.

    python tests/reference/run_paper_cases.py [--only fig4,fig7] [--seed 1]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

try:  # package import (python -m tests.reference.run_paper_cases, pytest)
    from .ivp_reference import reference_simulate
except ImportError:  # plain script
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from ivp_reference import reference_simulate

PLANT = dict(m11=5.5404, m22=9.6572, m33=0.0574, m23=0.0,
             Xu=-2.3015, Xuu=-8.2845, Yv=-8.0149, Yvv=-23.689, Yr=0.0,
             Nr=-0.0048, Nrr=-0.0089, Nv=0.0)
CONTROLLER = dict(cm11=5.5404, cm22=9.6572, cm33=0.0574, cXu=-2.3015, cXuu=-8.2845,
                  cNr=-0.0048, cNrr=-0.0089)
GAINS = dict(k1=0.2, k2=4.0, k3=2.0, k4=4.0, k5=4.0, ku=5.0, kr=5.0)
R0, VC = 0.15, 0.1


def base_cfg(**kw) -> dict:
    cfg = dict(PLANT)
    cfg.update(CONTROLLER)
    cfg.update(GAINS)
    cfg.update(r0=R0, known=True, vmax=VC, sigma2_in_A="gamma1", gamma3_unknown_gain="k4",
               velocity_feedback="relative", x0=-1.0, y0=-0.5, psi0=0.0)
    cfg.update(kw)
    return cfg


def const_current(beta_deg: float) -> dict:
    return dict(cur_t=[0.0], cur_speed=[VC], cur_dir=[math.radians(beta_deg)])


def paper_cases(seed: int = 1) -> dict[str, dict]:
    cases = {
        "fig4": base_cfg(known=True, duration=20.0, **const_current(-30.0)),
        "fig5": base_cfg(known=True, duration=20.0, **const_current(30.0)),
        "fig6": base_cfg(known=True, duration=40.0, **const_current(160.0)),
        "fig7": base_cfg(known=False, vmax=0.1, duration=40.0, **const_current(160.0)),
        "fig8": base_cfg(known=False, vmax=0.1, duration=40.0, **const_current(90.0)),
    }
    T, dt = 40.0, 0.5
    n = int(round(T / dt))
    dev = np.random.default_rng(seed).uniform(-45.0, 45.0, size=n)
    cases["fig9"] = base_cfg(known=False, vmax=0.1, duration=T,
                             cur_t=[i * dt for i in range(n)], cur_speed=[VC] * n,
                             cur_dir=[math.radians(160.0 + d) for d in dev])
    off = dict(m23=0.3943, Yr=-4.0075, Nv=-6.6667e-4)
    cases["fig10"] = base_cfg(known=False, vmax=0.1, duration=40.0, **off, **const_current(90.0))
    return cases


def _fmt(v, f="{:.4f}"):
    return "None" if v is None else f.format(v)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", default="")
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args(argv)
    cases = paper_cases(a.seed)
    names = [n for n in cases if not a.only or n in a.only.split(",")]
    hdr = (f"{'case':6} {'t_entry':>8} {'eps':>7} {'final':>7} {'#sw':>4} {'flips':>5} "
           f"{'#ev':>5} {'t1/t2/t3 [s]':>20} {'tau_u':>7} {'tau_r':>7} {'ab':>2} {'wall':>6}")
    rows, details = [], []
    for name in names:
        t0 = time.perf_counter()
        res = reference_simulate(cases[name])
        wall = time.perf_counter() - t0
        tim = res["time_in_mode"]
        rows.append(
            f"{name:6} {_fmt(res['t_entry'], '{:8.3f}')} {_fmt(res['eps_after_entry'], '{:7.4f}')} "
            f"{res['final_error']:7.4f} {len(res['switches']):4d} {res['sgn_flips']:5d} "
            f"{res['n_events']:5d} {tim[1]:6.2f}/{tim[2]:6.2f}/{tim[3]:6.2f} "
            f"{res['peak_tau_u']:7.3f} {res['peak_tau_r']:7.3f} "
            f"{('Y' if res['aborted'] else 'n'):>2} "
            f"{wall:6.2f}")
        sw = ", ".join(f"({t:.3f},{a_}->{b})" for t, a_, b in res["switches"][:10])
        details.append(f"{name}: first switches: {sw}")
    print(hdr)
    print("\n".join(rows))
    print()
    print("\n".join(details))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Whole-process time of `dpctl run scenarios/paper/fig7.yaml` (warm numba cache) against a
pure-Python RK4 of the same model, run the same way, and where dpctl's time goes.

Run: python benchmarks/bench_startup.py [--repeats N]
     python benchmarks/bench_startup.py --against OTHER_PYTHON [--against-cache DIR] [--repeats N]

The yardstick (`--pure-python`, below) is this file run as a process: it reads the same scenario
YAML, integrates the paper's plant under the unknown-current controller (dipolar field, gamma1 to
gamma3, the switching table, the dynamic level with analytic feedforward) with fixed-step RK4 at
the same step, re-testing the switching conditions once per step, in plain Python floats: what a
single run would cost without the compiled kernel. It writes no log. Both commands run
interleaved, `repeats` times each; the benchmark prints the medians of wall time and of CPU time
(user + sys, steadier on a loaded machine) and dpctl's ratio to the yardstick (target <= 0.6,
and <= 0.5 s of wall time on an idle machine). A third process, interleaved with both, is the
dependency floor (`DEPENDENCY_FLOOR`): it imports the other packages dpctl's run path loads and
does nothing else, so dpctl's time minus the floor's is what dpctl itself spends.

`--phases` prints the breakdown of one `dpctl run` in a fresh process (imports, validation,
kernel load, first call, simulation, log), with the environment defaults the console script
sets. `--against` times this Python's `dpctl run fig7` alternately with another install's (e.g.
a venv of an older commit), each with its own kernel cache (``DPCTL_CACHE_DIR`` here, and
`--against-cache` for the other), both from an empty working folder, the order swapped every
round, and prints both medians, their ranges and the ratio. All modes byte-compile dpctl's
modules first where that cache is missing (see `byte_compile_dpctl`), as a `pip install` leaves
them.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FIG7 = ROOT / "scenarios" / "paper" / "fig7.yaml"


# -- the pure-Python yardstick -----------------------------------------------------------------

def _pymod(a: float, b: float) -> float:
    return a % b  # Python's float %: the sign of the divisor, as the kernel's wrap


def pure_python_run(path: Path) -> dict[str, float]:
    """fig7-like scenario (unknown current, diagonal plant), fixed-step RK4 in plain Python."""
    import yaml

    sc = yaml.safe_load(path.read_text(encoding="utf-8"))
    v, c, ctl = sc["vehicle"], sc["current"], sc["controller"]
    g = ctl["gains"]
    m11, m22, m33 = v["m11"], v["m22"], v["m33"]
    Xu, Xuu, Yv, Yvv, Nr, Nrr = v["Xu"], v["Xuu"], v["Yv"], v["Yvv"], v["Nr"], v["Nrr"]
    Vc, beta = c["speed_mps"], math.radians(c["direction_deg"])
    Vn, r0 = ctl["vmax_mps"], ctl["r0_m"]
    k1, k2, k3, k4, ku, kr = g["k1"], g["k2"], g["k3"], g["k4"], g["ku"], g["kr"]
    T, dt = sc["simulation"]["duration_s"], sc["simulation"]["dt_s"]
    cx, cy = Vc * math.cos(beta), Vc * math.sin(beta)
    u2, u3 = k3 * Vn, -k3 * Vn  # unknown current: sigma 2 and 3 surge set-points
    pi, two_pi = math.pi, 2 * math.pi

    def rhs(s: list[float], sig: int) -> list[float]:
        x, y, psi, ur, vr, r = s
        cp, sp = math.cos(psi), math.sin(psi)
        xd = ur * cp - vr * sp + cx
        yd = ur * sp + vr * cp + cy
        if sig == 1:
            rn2 = x * x + y * y
            rn = math.sqrt(rn2)
            s1 = 1.0 if x * cp + y * sp >= 0.0 else -1.0
            s2 = 1.0 if x >= 0.0 else -1.0
            urd = -k1 * s1 * rn - s2 * Vn
            ffu = -k1 * s1 * (x * xd + y * yd) / rn
            eraw = psi - 2.0 * math.atan2(y, x)
            kk = k2
            dphi = 2.0 * (x * yd - y * xd) / rn2
        else:
            urd = u2 if sig == 2 else u3
            ffu = 0.0
            eraw = psi
            kk = k4
            dphi = 0.0
        e = _pymod(eraw + pi, two_pi) - pi
        alpha = -ku * (ur - urd) + ffu
        beta_r = -kr * (r + kk * e) - kk * (r - dphi)
        tau_u = m11 * alpha - m22 * vr * r - Xu * ur - Xuu * abs(ur) * ur
        tau_r = m33 * beta_r - (m11 - m22) * ur * vr - Nr * r - Nrr * abs(r) * r
        return [xd, yd, r,
                (m22 * vr * r + Xu * ur + Xuu * abs(ur) * ur + tau_u) / m11,
                (-m11 * ur * r + Yv * vr + Yvv * abs(vr) * vr) / m22,
                ((m11 - m22) * ur * vr + Nr * r + Nrr * abs(r) * r + tau_r) / m33]

    def next_sigma(sig: int, x: float, y: float) -> int:
        inside = x * x + y * y <= r0 * r0
        for _ in range(3):
            if sig == 1:
                n = (2 if x <= 0.0 else 3) if inside else 1
            else:
                n = sig if inside else 1
            if n == sig:
                break
            sig = n
        return sig

    psi0 = math.radians(sc["initial"].get("psi_deg", 0.0))
    s = [sc["initial"]["x"], sc["initial"]["y"], psi0,
         -Vc * math.cos(beta - psi0), -Vc * math.sin(beta - psi0), 0.0]
    sig = 1 if s[0] ** 2 + s[1] ** 2 > r0 * r0 else 3
    n = int(round(T / dt))
    h2, h6 = 0.5 * dt, dt / 6.0
    t_entry, switches = math.nan, 0
    for k in range(n + 1):
        ns = next_sigma(sig, s[0], s[1])
        if ns != sig:
            switches += 1
            sig = ns
        if math.isnan(t_entry) and math.hypot(s[0], s[1]) <= r0 + 1e-12:
            t_entry = k * dt
        if k == n:
            break
        a = rhs(s, sig)
        b = rhs([s[i] + h2 * a[i] for i in range(6)], sig)
        c3 = rhs([s[i] + h2 * b[i] for i in range(6)], sig)
        d = rhs([s[i] + dt * c3[i] for i in range(6)], sig)
        s = [s[i] + h6 * (a[i] + 2.0 * b[i] + 2.0 * c3[i] + d[i]) for i in range(6)]
    return {"t_entry_s": t_entry, "switches": switches, "final_error_m": math.hypot(s[0], s[1])}


# -- timing ------------------------------------------------------------------------------------

def timed(cmd: list[str], env: dict[str, str] | None = None, cwd: str | None = None
          ) -> tuple[float, float, str]:
    """(wall s, CPU s of the child: user + sys, stdout) of one process."""
    before = os.times()
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=cwd)
    wall = time.perf_counter() - t0
    after = os.times()
    if done.returncode not in (0, 1):
        sys.exit(f"{' '.join(cmd)} failed ({done.returncode}):\n{done.stderr}")
    cpu = (after.children_user - before.children_user) + (after.children_system
                                                          - before.children_system)
    return wall, cpu, done.stdout


def phases() -> None:
    """One `dpctl run fig7` in this (fresh) process, phase by phase (wall and CPU seconds)."""
    marks = [(time.perf_counter(), time.process_time())]

    def mark() -> None:
        marks.append((time.perf_counter(), time.process_time()))

    import dpctl.cli  # typer, the CLI

    dpctl.cli.process_defaults()  # as the console script sets them
    mark()
    from dpctl.scenario.loader import load_scenario

    scenario = load_scenario(FIG7)
    mark()
    from dpctl.cache import kernel_module
    from dpctl.log.writer import write_log
    from dpctl.simulate import simulate
    from dpctl.verdict import evaluate

    mark()
    kernel_module()  # import numba and the kernel, as the CLI does
    mark()
    simulate(scenario, log_every=10**9)  # the first call (numba: its first dispatch)
    mark()
    traj = simulate(scenario)
    verdict = evaluate(scenario, traj.metrics)
    mark()
    with tempfile.TemporaryDirectory() as d:
        write_log(Path(d) / "fig7.mcap", traj, verdict)
    mark()
    names = ["import the CLI (typer)", "import + validate the scenario",
             "import simulate, verdict, writer", "import numba and the kernel",
             "first call (load from numba's cache)", "simulate 40 s at 1 kHz + verdict",
             "write the MCAP log"]
    print(f"  {'phase':<34} {'wall s':>7} {'CPU s':>7}")
    for name, (w0, c0), (w1, c1) in zip(names, marks[:-1], marks[1:], strict=True):
        print(f"  {name:<34} {w1 - w0:7.3f} {c1 - c0:7.3f}")
    (w0, c0), (w1, c1) = marks[0], marks[-1]
    print(f"  {'total in process':<34} {w1 - w0:7.3f} {c1 - c0:7.3f}  "
          f"(numba imported: {'numba' in sys.modules})")


#: the floor under any `dpctl run`: a process that only imports the third-party packages dpctl's
#: run path loads (numpy, pydantic with one model built, typer, PyYAML, zstandard) and does
#: nothing else, with the environment defaults of the console script and its exit without
#: teardown. No change inside dpctl can take a run below it.
DEPENDENCY_FLOOR = """
import os
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("PYDANTIC_DISABLE_PLUGINS", "1")
import numpy, typer, yaml, zstandard
from pydantic import BaseModel, ConfigDict

class Floor(BaseModel):
    model_config = ConfigDict(extra="forbid")
    x: float = 0.0

Floor.model_validate({"x": 1.0})
os._exit(0)
"""


def byte_compile_dpctl(say: bool = True) -> None:
    """Byte-compile dpctl's modules where their cache is missing or stale, as `pip install`
    does. An editable install under PYTHONDONTWRITEBYTECODE never writes it, and every process
    would compile about 30 modules from source (about 0.2 s on a slow machine): not what a
    user's installed dpctl does."""
    import compileall
    import importlib.util

    spec = importlib.util.find_spec("dpctl")
    if spec is None or spec.origin is None:
        sys.exit("dpctl is not installed in this Python")
    package = Path(spec.origin).parent
    compileall.compile_dir(package, quiet=1)
    if say:
        print(f"(dpctl's modules in {package} are byte-compiled, as `pip install` leaves them)")


def against(other: str, other_cache: str | None, repeats: int) -> None:
    """`dpctl run fig7` of this Python and of `other`, alternated (see the module's docstring)."""
    byte_compile_dpctl()
    subprocess.run([other, "-c", "import compileall, pathlib, dpctl; compileall.compile_dir("
                    "pathlib.Path(dpctl.__file__).parent, quiet=1)"], check=True)
    envs = {"this": dict(os.environ), "other": dict(os.environ)}
    if other_cache is not None:
        envs["other"]["DPCTL_CACHE_DIR"] = other_cache
    pythons = {"this": sys.executable, "other": other}
    walls: dict[str, list[float]] = {"this": [], "other": []}
    with tempfile.TemporaryDirectory() as work:
        def run(key: str) -> float:
            out = Path(work) / key
            cmd = [pythons[key], "-m", "dpctl", "run", str(FIG7), "--out", str(out), "--quiet"]
            return timed(cmd, envs[key], cwd=work)[0]

        for key in walls:
            run(key)  # warm each one's cache
        for i in range(repeats):
            for key in (("this", "other") if i % 2 == 0 else ("other", "this")):
                walls[key].append(run(key))
    med = {k: statistics.median(v) for k, v in walls.items()}
    print(f"whole process `dpctl run fig7.yaml` (warm cache, with its MCAP log), {repeats} "
          "alternated runs each, wall time:")
    for key, label in (("this", sys.executable), ("other", other)):
        print(f"  {label}: median {med[key]:.3f} s, range {min(walls[key]):.3f}-"
              f"{max(walls[key]):.3f} s")
    print(f"  ratio this / other (medians): {med['this'] / med['other']:.2f} (target <= 2)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--pure-python", type=Path, metavar="SCENARIO",
                    help="run the yardstick on SCENARIO in this process and print its metrics")
    ap.add_argument("--phases", action="store_true", help="print the breakdown of one run")
    ap.add_argument("--against", metavar="PYTHON", help="another install's interpreter: time "
                    "its `dpctl run fig7` alternately with this one's")
    ap.add_argument("--against-cache", metavar="DIR", help="DPCTL_CACHE_DIR for --against "
                    "(default: the same as this one's)")
    args = ap.parse_args()
    if args.pure_python is not None:
        print(pure_python_run(args.pure_python))
        return
    if args.against is not None:
        against(args.against, args.against_cache, args.repeats)
        return
    if args.phases:
        byte_compile_dpctl(say=False)
        phases()
        return

    py = sys.executable
    byte_compile_dpctl()
    with tempfile.TemporaryDirectory() as out:
        dpctl_cmd = [py, "-m", "dpctl", "run", str(FIG7), "--out", out, "--quiet"]
        yard_cmd = [py, str(Path(__file__).resolve()), "--pure-python", str(FIG7)]
        floor_cmd = [py, "-c", DEPENDENCY_FLOOR]
        timed(dpctl_cmd)  # warm numba's cache (compiles once after an install or an edit)
        runs: dict[str, list[tuple[float, float]]] = {"dpctl": [], "python": [], "floor": []}
        for _ in range(args.repeats):
            w, c, _ = timed(dpctl_cmd)
            runs["dpctl"].append((w, c))
            w, c, yard_out = timed(yard_cmd)
            runs["python"].append((w, c))
            w, c, _ = timed(floor_cmd)
            runs["floor"].append((w, c))
    med = {k: (statistics.median(w for w, _ in v), statistics.median(c for _, c in v))
           for k, v in runs.items()}
    (dw, dc), (pw, pc), (fw, fc) = med["dpctl"], med["python"], med["floor"]
    print(f"whole process, median of {args.repeats}, interleaved (wall / CPU user+sys):")
    print(f"  dpctl run fig7.yaml (warm cache, with its MCAP log)  {dw:6.3f} s / {dc:6.3f} s")
    print(f"  pure-Python RK4 of the same model (no log)          {pw:6.3f} s / {pc:6.3f} s")
    print(f"  the dependency floor (imports only, see DEPENDENCY_FLOOR) {fw:6.3f} s / {fc:6.3f} s")
    print(f"  ratio dpctl / pure Python: wall {dw / pw:.2f}, CPU {dc / pc:.2f} (target <= 0.6)")
    print(f"  ratio floor / pure Python: wall {fw / pw:.2f}, CPU {fc / pc:.2f}; dpctl's own "
          f"work above the floor: {dw - fw:.3f} s wall, {dc - fc:.3f} s CPU")
    print(f"  yardstick's result: {yard_out.strip()}")
    print("breakdown of one run, as `dpctl run` does it:")
    print(timed([py, str(Path(__file__).resolve()), "--phases"])[2].rstrip())
    print("(CPU seconds are steadier than wall seconds when other processes share the cores)")


if __name__ == "__main__":
    main()

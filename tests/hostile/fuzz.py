"""The fuzzing harness of the hostile-input tests: hypothesis strategies that mutate a
scenario (every leaf field of the scenario models, plus the optional sections) and the
content of a real log (messages, metadata, the attached scenario; CRCs recomputed), and one
`attempt` that runs the real CLI in-process with a 20 s watchdog and judges the outcome:
exit 0/1/2 only, no traceback, no internal error, nothing written outside --out."""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import os
import signal
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from hypothesis import strategies as st
from pydantic import BaseModel

from dpctl.scenario.models import Scenario
from hostile.tools import BASE, edit_log, files_under, meta, set_path

#: limits the fuzzer never touches (set low in the fuzz base, so that every accepted run is
#: short: a limit a user raises is a run the user asked for)
LIMITS = ("simulation.max_steps", "simulation.max_log_mb", "simulation.max_current_samples",
          "simulation.max_noise_samples")
FUZZ_BASE = copy.deepcopy(BASE)
FUZZ_BASE["simulation"].update({"duration_s": 1, "max_steps": 20_000, "max_log_mb": 5,
                                "max_current_samples": 20_000, "max_noise_samples": 20_000})

HOSTILE = [math.nan, math.inf, -math.inf, 1e308, -1e308, -0.0, 0.0, 5e-324, -5e-324, 1e-12,
           1e-300, 1, -1, 2, 0.5, 1e9, 1e18, 2**63, 2**64, -(2**63), 10**30, 360.0, -720.0,
           "1e18", ".nan", "x", "", " ", "../../etc/passwd", "/dev/zero", "\x00", "a" * 300,
           None, True, False, [], {}, [1, 2, 3], [[0, 0.1, 0], [5e-324, 0.2, 10]],
           {"a": 1}, "<script>alert(1)</script>"]

SECTIONS = {
    "current.variation": [
        {"kind": "uniform_deviation", "hold_s": 0.1, "half_width_deg": 30, "seed": 3},
        {"kind": "gauss_markov", "gauss_markov": {
            "sample_s": 0.05, "speed": {"time_constant_s": 1, "sigma_mps": 0.02},
            "direction": {"time_constant_s": 1, "sigma_deg": 10, "max_deviation_deg": 30}}},
        {"kind": "schedule", "schedule": {"interpolation": "linear", "rows": [
            [0, 0.1, 0], [0.3, 0.2, 90], [0.6, 0.0, 180]]}},
        {"kind": "schedule", "schedule": {"rows": [[0, 0.1, 0], [0.5, 0.3, -90]]}},
    ],
    "actuators": [{"tau_u_max_n": 1.0, "tau_r_max_nm": 0.05, "tau_u_rate_nps": 5.0,
                   "tau_r_rate_nmps": 1.0}],
    "sensors": [{"noise_std": {"x_m": 0.01, "psi_deg": 1.0}, "bias": {"u_mps": 0.01},
                 "seed": 4}],
    "controller.sample_rate_hz": [50.0],
    "controller.model_error_pct": [{"m22": "+20 %", "Xu": -15}],
    "controller.model": [{"m11": 6.0, "Nr": -0.01}],
    "initial.relative_velocity": [{"u_r_mps": 0.1, "v_r_mps": -0.1, "r_radps": 0.2}],
}


def _leaves(model: type[BaseModel], prefix: str = "") -> list[str]:
    out = []
    for name, info in model.model_fields.items():
        path = f"{prefix}{name}"
        sub = [a for a in typing.get_args(info.annotation) or (info.annotation,)
               if isinstance(a, type) and issubclass(a, BaseModel)]
        if sub:
            out += _leaves(sub[0], path + ".")
        else:
            out.append(path)
    return out


FIELDS = [p for p in _leaves(Scenario) if p not in LIMITS]


@st.composite
def scenario_mutation(draw: st.DrawFn) -> dict[str, Any]:
    """The fuzz base with 0-2 optional sections switched on and 1-4 hostile leaf values."""
    d = copy.deepcopy(FUZZ_BASE)
    for path in draw(st.lists(st.sampled_from(sorted(SECTIONS)), max_size=2, unique=True)):
        set_path(d, path, copy.deepcopy(draw(st.sampled_from(SECTIONS[path]))))
        if path in ("sensors", "actuators"):
            set_path(d, "controller.sample_rate_hz", 50.0)
    for _ in range(draw(st.integers(1, 4))):
        path = draw(st.sampled_from(FIELDS))
        value = draw(st.one_of(
            st.sampled_from(HOSTILE), st.floats(), st.integers(), st.text(max_size=8),
            # plausible values, so that many mutants are valid and run
            st.floats(-10, 10), st.floats(1e-4, 1e3), st.integers(0, 1000)))
        with contextlib.suppress(TypeError, AttributeError):  # a leaf under a scalar
            set_path(d, path, value)
    return d


def _paths(obj: Any, prefix: tuple = ()) -> list[tuple]:
    if isinstance(obj, dict):
        out = [prefix] if prefix else []
        for k, v in obj.items():
            out += _paths(v, (*prefix, k))
        return out
    if isinstance(obj, list):
        out = [prefix]
        for i, v in enumerate(obj[:3]):
            out += _paths(v, (*prefix, i))
        return out
    return [prefix]


def _set(obj: Any, path: tuple, value: Any) -> Any:
    if not path:
        return value
    obj[path[0]] = _set(obj[path[0]], path[1:], value)
    return obj


@st.composite
def log_mutation(draw: st.DrawFn) -> Any:
    """An edit of a log's records: a JSON value of a message or a metadata entry replaced by
    a hostile one (or deleted), or the attached scenario mutated."""
    target = draw(st.sampled_from(["state", "mode", "flip", "metrics", "verdict", "info",
                                   "scenario"]))
    pick = draw(st.integers(0, 10**6))
    value = draw(st.one_of(st.sampled_from(HOSTILE), st.floats(), st.integers()))
    delete = draw(st.integers(0, 9)) == 0
    scen = draw(scenario_mutation()) if target == "scenario" else None

    def edit(rec: dict[str, Any]) -> None:
        if target == "scenario":
            att = next(a for a in rec["attachments"] if a["name"] == "scenario.yaml")
            att["data"] = yaml.safe_dump(scen).encode()
            return
        if target in ("metrics", "verdict", "info"):
            m = meta(rec, {"metrics": "dpctl.metrics", "verdict": "dpctl.verdict",
                           "info": "dpctl"}[target])
            key = sorted(m)[pick % len(m)]
            if delete:
                del m[key]
                return
            if target == "info":
                m[key] = str(value)
                return
            doc = json.loads(m[key])
            paths = _paths(doc) or [()]
            m[key] = json.dumps(_set(doc, paths[pick % len(paths)], value))
            return
        msgs = [x for x in rec["messages"] if x["topic"] == f"/dpctl/{target}"]
        if not msgs:
            return
        msg = msgs[pick % len(msgs)]
        doc = json.loads(msg["data"])
        key = sorted(doc)[pick % len(doc)]
        if delete:
            del doc[key]
        else:
            doc[key] = value
        msg["data"] = json.dumps(doc).encode()

    edit.__doc__ = f"{target} <- {value!r}{' (deleted)' if delete else ''}"
    return edit


# -- one attempt -------------------------------------------------------------------------------

class Hang(BaseException):
    """The watchdog fired: the command ran longer than its budget."""


@dataclass
class Tally:
    """What a campaign saw."""

    attempts: int = 0
    by_code: dict[int, int] = field(default_factory=dict)
    internal: list[str] = field(default_factory=list)
    tracebacks: list[str] = field(default_factory=list)
    hangs: list[str] = field(default_factory=list)
    outside: list[str] = field(default_factory=list)
    passed: list[str] = field(default_factory=list)  # exit 0: what was accepted as it is
    slowest_s: float = 0.0

    def clean(self) -> bool:
        return not (self.internal or self.tracebacks or self.hangs or self.outside)

    def summary(self) -> str:
        codes = ", ".join(f"exit {k}: {v}" for k, v in sorted(self.by_code.items()))
        return (f"{self.attempts} attempts ({codes}); exit 3: {len(self.internal)}, "
                f"tracebacks: {len(self.tracebacks)}, hangs > 20 s: {len(self.hangs)}, writes "
                f"outside --out: {len(self.outside)}; slowest {self.slowest_s:.2f} s")


#: where a hang's stacks (every thread) are written, if set
HANG_DUMP: list[Any] = []


def _on_alarm(signum: int, frame: Any) -> None:
    if HANG_DUMP:
        import faulthandler

        faulthandler.dump_traceback(HANG_DUMP[0], all_threads=True)
    raise Hang


def attempt(args: list[str], sandbox: Path, out: Path, tally: Tally, label: str,
            budget_s: int = 20) -> int | None:
    """`dpctl ARGS` in-process (cwd = sandbox) under a watchdog; record the outcome."""
    import time

    from dpctl.cli import main

    before = files_under(sandbox)
    err, std = io.StringIO(), io.StringIO()
    old = signal.signal(signal.SIGALRM, _on_alarm)
    cwd = os.getcwd()
    t0 = time.monotonic()
    code: int | None = None
    try:
        os.chdir(sandbox)
        signal.alarm(budget_s)
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(std):
            code = main(args)
    except Hang:
        tally.hangs.append(label)
        if HANG_DUMP:
            HANG_DUMP[0].write(f"^^^ {label}\n{' '.join(args)}\n".encode())
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
        os.chdir(cwd)
    tally.slowest_s = max(tally.slowest_s, time.monotonic() - t0)
    tally.attempts += 1
    text = err.getvalue()
    if code is not None:
        tally.by_code[code] = tally.by_code.get(code, 0) + 1
        if code == 0:
            tally.passed.append(label)
        if code not in (0, 1, 2):
            tally.internal.append(f"{label}: exit {code}: {text[-300:]}")
    if "Traceback" in text:
        tally.tracebacks.append(f"{label}: {text[-300:]}")
    after = files_under(sandbox)
    rel_out = str(out.relative_to(sandbox))
    for p, stamp in after.items():
        if (p not in before or before[p] != stamp) and not (
                p == rel_out or p.startswith(rel_out + os.sep)):
            tally.outside.append(f"{label}: {p}")
    return code


def scenario_attempt(data: dict[str, Any], sandbox: Path, tally: Tally, k: int) -> None:
    """validate, then run (with a log, JSON and JUnit) one mutated scenario."""
    f = sandbox / f"case{k}.yaml"
    try:
        f.write_text(yaml.safe_dump(data, sort_keys=False, allow_unicode=True))
    except (ValueError, yaml.YAMLError):
        return  # not representable as YAML (e.g. a NUL): not a file a user can give
    out = sandbox / f"out{k}"
    label = f"scenario {k}: {json.dumps(data, default=str)}"
    code = attempt(["validate", str(f)], sandbox, out, tally, label)
    if code == 0:
        attempt(["run", str(f), "--out", str(out), "--json", str(out / "r.json"),
                 "--junit", str(out / "r.xml"), "-q"], sandbox, out, tally, label)


def log_attempt(src: Path, edit: Any, sandbox: Path, tally: Tally, k: int) -> None:
    """report one content-mutated log (valid CRCs)."""
    f = sandbox / f"log{k}.mcap"
    try:
        edit_log(src, f, edit)
    except (ValueError, TypeError, OverflowError):
        return  # json could not encode the value (not a log anyone can write)
    out = sandbox / f"rep{k}"
    attempt(["report", str(f), "--out", str(out), "--format", "json", "-q"], sandbox, out,
            tally, f"log {k} ({src.name}): {edit.__doc__}")


# -- the Python API after validation -------------------------------------------------------------

@st.composite
def api_mutation(draw: st.DrawFn) -> tuple[dict[str, Any], list[tuple[str, Any]]]:
    """A valid scenario (the fuzz base, maybe with an optional section) and 1-3 assignments
    made to the validated object afterwards (``s.simulation.dt_s = nan``), any leaf, limits
    included: the API must judge them as a file would."""
    d = copy.deepcopy(FUZZ_BASE)
    for path in draw(st.lists(st.sampled_from(sorted(SECTIONS)), max_size=1)):
        set_path(d, path, copy.deepcopy(draw(st.sampled_from(SECTIONS[path]))))
        if path in ("sensors", "actuators"):
            set_path(d, "controller.sample_rate_hz", 50.0)
    changes = draw(st.lists(st.tuples(
        st.sampled_from(_leaves(Scenario)),
        st.one_of(st.sampled_from(HOSTILE), st.floats(), st.integers(), st.floats(-10, 10),
                  st.floats(1e-4, 1e3))), min_size=1, max_size=3))
    return d, changes


def _assign(obj: Any, path: str, value: Any) -> bool:
    """setattr along a dotted path of models; False where a parent is not a model."""
    *parents, last = path.split(".")
    for p in parents:
        obj = getattr(obj, p, None)
        if not isinstance(obj, BaseModel):
            return False
    setattr(obj, last, copy.deepcopy(value))
    return True


def _plain(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    return v


def _file_accepts(s: Any) -> bool | None:
    """Whether a scenario file holding `s`'s content now validates (None: not writable as
    YAML, e.g. a value pydantic cannot even dump)."""
    import warnings

    from dpctl.errors import InputError
    from dpctl.scenario.loader import scenario_from_text

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            text = yaml.safe_dump(_plain(s.model_dump()), allow_unicode=True)
    except Exception:
        return None
    try:
        scenario_from_text(text)
    except InputError:
        return False
    return True


def api_attempt(data: dict[str, Any], changes: list[tuple[str, Any]], tally: Tally,
                k: int, budget_s: int = 20) -> None:
    """Validate `data`, make the assignments, then `dpctl.simulate` it (and `simulate_many`):
    an InputError (exit 2 for the CLI) or a run; any other exception counts as exit 3."""
    import time
    import traceback

    import dpctl
    from dpctl.errors import InputError
    from dpctl.scenario.loader import scenario_from_text

    label = f"api {k}: {json.dumps(changes, default=str)[:300]}"
    s = scenario_from_text(yaml.safe_dump(data))
    if not any([_assign(s, p, v) for p, v in changes]):
        return
    file_ok = _file_accepts(s)  # the oracle: what `dpctl validate` says of the same content
    old = signal.signal(signal.SIGALRM, _on_alarm)
    t0 = time.monotonic()
    code = None
    try:
        signal.alarm(budget_s)
        try:
            dpctl.simulate(s)
            dpctl.simulate_many([s])
            code = 0
        except InputError as exc:
            code = 2
            if not exc.problems or any(not str(p) for p in exc.problems):
                tally.internal.append(f"{label}: an InputError without problems")
        except Hang:
            tally.hangs.append(label)
        except Exception:
            code = 3
            tally.internal.append(f"{label}: {traceback.format_exc()[-400:]}")
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    tally.slowest_s = max(tally.slowest_s, time.monotonic() - t0)
    tally.attempts += 1
    if code is not None:
        tally.by_code[code] = tally.by_code.get(code, 0) + 1
        if code == 0:
            tally.passed.append(label)
        if file_ok is not None and code in (0, 2) and (code == 0) != file_ok:
            tally.internal.append(f"{label}: the API {'ran' if code == 0 else 'refused'} what "
                                  f"a file {'accepts' if file_ok else 'refuses'}")


# -- falsify and envelope files --------------------------------------------------------------

ROOT = Path(__file__).resolve().parents[2]
#: the shipped search files the campaign mutates (their `base:` resolves in the sandbox's copy)
SEARCH_FILES = [*sorted((ROOT / "scenarios" / "falsify").glob("*.yaml")),
                *sorted((ROOT / "scenarios" / "envelope").glob("*.yaml")),
                *sorted((ROOT / "scenarios" / "tune").glob("*.yaml"))]


@st.composite
def search_mutation(draw: st.DrawFn) -> tuple[str, Any]:
    """One shipped falsify or envelope file with 0-2 of its values (any depth: a number, a
    range, a whole section) replaced by a hostile one."""
    src = draw(st.sampled_from(SEARCH_FILES))
    data = yaml.safe_load(src.read_text(encoding="utf-8"))
    for _ in range(draw(st.integers(0, 2))):  # 0: the file as shipped (it runs)
        path = draw(st.sampled_from(_paths(data)))
        value = draw(st.one_of(st.sampled_from(HOSTILE), st.floats(), st.integers(),
                               st.floats(-10, 10), st.floats(1e-9, 1e9)))
        data = _set(data, path, copy.deepcopy(value))
    return f"{src.parent.name}/{src.name}", data


def search_sandbox(sandbox: Path) -> None:
    """The sandbox's copy of the scenario folders the search files name as their base."""
    import shutil

    for sub in ("paper", "falsify", "envelope", "tune"):
        (sandbox / "scenarios" / sub).mkdir(parents=True, exist_ok=True)
    for f in (ROOT / "scenarios" / "paper").glob("*.yaml"):
        shutil.copy2(f, sandbox / "scenarios" / "paper" / f.name)


def search_attempt(src: str, data: Any, sandbox: Path, tally: Tally, k: int,
                   run_every: int = 10) -> None:
    """validate one mutated falsify/envelope/tune file; run every `run_every`-th falsify or
    envelope file it accepts (falsify on a budget of 2 simulations, in this process; envelope as
    written; a tuning runs hundreds of simulations per round, so tune files are validated
    only: tests/test_tune.py runs small ones)."""
    kind = src.split("/")[0]
    f = sandbox / "scenarios" / kind / f"case{k}.yaml"
    try:
        f.write_text(yaml.safe_dump(data, sort_keys=False, allow_unicode=True))
    except (ValueError, yaml.YAMLError):
        return  # not representable as YAML
    out = sandbox / f"out{k}"
    label = f"{src} {k}: {json.dumps(data, default=str)[:400]}"
    code = attempt(["validate", str(f)], sandbox, out, tally, label)
    if code == 0 and k % run_every == 0 and kind != "tune":
        cmd = ["falsify", str(f), "--out", str(out), "--budget", "2", "--workers", "1", "-q"] \
            if kind == "falsify" else ["envelope", str(f), "--out", str(out), "--workers", "1",
                                       "-q"]
        attempt(cmd, sandbox, out, tally, label, budget_s=300)

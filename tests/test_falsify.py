"""dpctl falsify: file validation with positions, admissible adversaries by construction,
determinism across worker counts, counterexamples that replay bit for bit, margin continuity."""

from __future__ import annotations

import contextlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest

from dpctl.cli import main
from dpctl.errors import InputError
from dpctl.falsify.adversary import build_problem
from dpctl.falsify.batch import BatchEvaluator
from dpctl.falsify.load import falsify_from_text, load_falsify
from dpctl.falsify.margins import judged_of_verdict, objective
from dpctl.falsify.methods import METHODS, Stop, make_method
from dpctl.falsify.search import run_search
from dpctl.simulate import simulate_many
from dpctl.verdict import evaluate

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted((ROOT / "scenarios" / "falsify").glob("*.yaml"))

# a short Fig. 7 set-up (unknown current, vmax 0.1 m/s): 12 s, 2 ms steps
BASE = """\
  base:
    current: {speed_mps: 0.1, direction_deg: 160}
    controller: {knows_current: false, vmax_mps: 0.1, r0_m: 0.15}
    initial: {x: -1.0, y: -0.5}
    simulation: {duration_s: 12, dt_s: 0.002}
    criteria: {eps_m: EPS}
"""


def falsify_text(eps: float = 0.2, adversary: str = "", search: str = "", extra: str = ""
                 ) -> str:
    adversary = adversary or ("    current: {pieces: 6, speed_mps: [0.1, 0.1], "
                              "max_turn_rate_degps: 45}\n")
    search = search or "    budget: 24\n    seed: 3\n    population: 8\n"
    return (f"falsify:\n  name: t\n{extra}{BASE.replace('EPS', str(eps))}  targets: [eps_m]\n"
            f"  adversary:\n{adversary}  search:\n{search}")


def problems_of(text: str) -> list[str]:
    with pytest.raises(InputError) as exc:
        falsify_from_text(text, "f.yaml")
    return [str(p) for p in exc.value.problems]


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_shipped_falsification_files_load(path: Path) -> None:
    space = build_problem(load_falsify(path))
    assert space.dim >= 2


def test_fig7_adversary_is_the_issues_case() -> None:
    space = build_problem(load_falsify(ROOT / "scenarios/falsify/fig7-adversarial-current.yaml"))
    assert space.dim == 40 and space.current is not None
    assert space.current.n_points == 40 and space.current.piece_s == 1.0
    s = space.scenario(np.full(40, 0.5), "x")
    assert s.eps_m == 0.25 and s.controller.vmax_mps == 0.1 and not s.controller.knows_current


@pytest.mark.parametrize("adversary, where, words", [
    ("    current: {pieces: 4, piece_s: 1.0}\n", "f.yaml:11:14", "exactly one of pieces"),
    ("    current: {pieces: 4, speed_mps: [0.0, 0.2]}\n", "f.yaml:11:37",
     "above the controller's bound vmax_mps"),
    ("    current: {pieces: 4, direction_deg: [90, 0]}\n", "f.yaml:11:41", "lo <= hi"),
    ("    curent: {pieces: 4}\n", "f.yaml:11:5", "did you mean 'current'"),
    ("    parameters: {controller.gains.kk1: [0.1, 0.3]}\n", "f.yaml:11:18",
     "did you mean 'controller.gains.k1'"),
    ("    parameters: {controller.gains.k3: [0.5, 3.0]}\n", "f.yaml:11:39",
     "controller.gains.k3: must be > 1"),
    ("    initial: {annulus: {r_min_m: 2.0, r_max_m: 1.0}}\n", "f.yaml:11:24",
     "must not exceed r_max_m"),
    ("    parameters: {current.speed_mps: [0.0, 0.1]}\n    current: {pieces: 2}\n",
     "f.yaml:11:18", "chosen by the adversary's current section"),
])
def test_bad_adversaries_are_positioned(adversary: str, where: str, words: str) -> None:
    found = problems_of(falsify_text(adversary=adversary))
    assert any(p.startswith(where) and words in p for p in found), found


@pytest.mark.parametrize("search, where, words", [
    ("    budget: 0\n", "f.yaml:13:13", "must be >= 1"),
    ("    method: cma\n", "f.yaml:13:13", "must be one of cmaes, bipop, de, random"),
    ("    sed: 1\n", "f.yaml:13:5", "did you mean 'seed'"),
])
def test_bad_search_sections_are_positioned(search: str, where: str, words: str) -> None:
    found = problems_of(falsify_text(search=search))
    assert any(p.startswith(where) and words in p for p in found), found


def test_bad_file_exits_2_with_file_line_col(tmp_path: Path, capsys: pytest.CaptureFixture
                                             ) -> None:
    f = tmp_path / "bad.yaml"
    f.write_text(falsify_text().replace("targets: [eps_m]", "targets: [eps]"))
    assert main(["falsify", str(f), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"{f}:9:" in err and "unknown criterion 'eps'" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()
    f.write_text(falsify_text().replace("  base:\n", "  base: nowhere.yaml\n  unused:\n"))
    assert main(["falsify", str(f), "--out", str(tmp_path / "out")]) == 2
    assert main(["validate", str(f)]) == 2
    f.write_text(falsify_text())
    assert main(["falsify", str(f), "--out", str(tmp_path / "o"), "--method", "nope"]) == 2
    assert main(["validate", str(f)]) == 0


def test_candidates_are_admissible_by_construction() -> None:
    loaded = falsify_from_text(falsify_text(adversary=(
        "    current: {piece_s: 0.5, speed_mps: [0.02, 0.1], direction_deg: [10, 200],\n"
        "              max_turn_rate_degps: 30, max_speed_rate_mps2: 0.01}\n"
        "    initial: {annulus: {r_min_m: 0.5, r_max_m: 2.0}, psi_deg: [-90, 90]}\n"
        "    parameters: {controller.gains.k1: [0.1, 0.4], controller.gains.k4: [3, 3]}\n")))
    space = build_problem(loaded)
    n = 24  # pieces of 0.5 s over 12 s
    assert space.dim == 2 * n + 2 + 1 + 1  # directions, speeds, r and bearing, psi, k1
    rng = np.random.default_rng(0)
    for u in rng.random((200, space.dim)):
        s = space.scenario(u, "x")
        rows = np.array(s.current.variation.schedule.rows)
        assert rows.shape == (n, 3) and np.allclose(rows[:, 0], 0.5 * np.arange(n))
        assert np.all(np.abs(np.diff(rows[:, 2])) <= 30 * 0.5 + 1e-12)
        assert np.all((rows[:, 2] >= 10) & (rows[:, 2] <= 200))
        assert np.all(np.abs(np.diff(rows[:, 1])) <= 0.01 * 0.5 + 1e-12)
        assert np.all((rows[:, 1] >= 0.02 - 1e-15) & (rows[:, 1] <= 0.1 + 1e-15))
        r = math.hypot(s.initial.x, s.initial.y)
        assert 0.5 - 1e-12 <= r <= 2.0 + 1e-12 and -90 <= s.initial.psi_deg <= 90
        assert 0.1 <= s.controller.gains.k1 <= 0.4 and s.controller.gains.k4 == 3
    # the extreme turns are reachable: all-ones turns right at the full rate until the range ends
    s = space.scenario(np.ones(space.dim), "x")
    dirs = np.array(s.current.variation.schedule.rows)[:, 2]
    assert dirs[0] == 200 and np.all(dirs == 200)
    s = space.scenario(np.r_[0.0, np.ones(space.dim - 1)], "x")
    dirs = np.array(s.current.variation.schedule.rows)[:, 2]
    assert np.allclose(np.diff(dirs)[:6], 15.0)


def drive(method: str, dim: int, seed: int, population: int | None, f: Any, budget: int,
          purpose: str = "falsify") -> list[np.ndarray]:
    """Run a method on the batch objective f (x -> values) for `budget` evaluations; its
    generations in order."""
    opt = make_method(method, dim, seed, population, purpose=purpose)
    gens: list[np.ndarray] = []

    def evaluate(x: np.ndarray) -> np.ndarray:
        done = sum(len(g) for g in gens)
        if done >= budget:
            raise Stop
        x = np.asarray(x)[: budget - done]
        assert x.ndim == 2 and x.shape[1] == dim and x.min() >= 0 and x.max() <= 1
        gens.append(x.copy())
        if done + len(x) >= budget:
            raise Stop
        return f(x)

    with contextlib.suppress(Stop):
        opt.run(evaluate)
    return gens


@pytest.mark.parametrize("method", sorted(METHODS))
def test_methods_depend_on_their_seed_only(method: str) -> None:
    def trace(seed: int) -> list[np.ndarray]:
        return drive(method, 5, seed, 6, lambda x: ((x - 0.3) ** 2).sum(axis=1), 60)

    a, b, c = trace(7), trace(7), trace(8)
    assert sum(len(x) for x in a) == 60
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))


def test_cmaes_beats_random_on_a_smooth_problem() -> None:
    """The optimiser plumbing works (values reach cma and scipy): a quadratic in 10 dims."""
    best = {}
    for m, purpose in (("cmaes", "tune"), ("bipop", "tune"), ("cmaes", "falsify"),
                       ("random", "falsify"), ("de", "falsify")):
        gens = drive(m, 10, 1, 12, lambda x: ((x - 0.2) ** 2).sum(axis=1), 600, purpose)
        best[m, purpose] = min(float(((g - 0.2) ** 2).sum(axis=1).min()) for g in gens)
    random = best["random", "falsify"]
    assert best["cmaes", "tune"] < random / 10
    assert best["bipop", "tune"] < random / 10
    assert best["cmaes", "falsify"] < random / 3  # half its budget explores
    assert best["de", "falsify"] < random / 5


def test_cmaes_restarts_from_fresh_points_with_a_growing_population() -> None:
    """IPOP: once a run converges cma restarts it from a new random point with twice the
    population, not from the best point so far."""
    gens = drive("cmaes", 4, 3, 6, lambda x: ((x - 0.5) ** 2).sum(axis=1), 3000)
    sizes = [len(g) for g in gens[:-1]]
    assert sizes[0] == 6 and 12 in sizes and 24 in sizes
    first_big = next(i for i, n in enumerate(sizes) if n == 12)
    # the restart's first generation is spread around a fresh start, not the optimum 0.5
    assert np.abs(gens[first_big].mean(axis=0) - 0.5).max() > 0.02 or \
        gens[first_big].std(axis=0).min() > 0.05



def test_cmaes_opens_with_its_bound_biased_design_then_starts_cma_from_its_best() -> None:
    """The design's generations come first: the upper corner, the lower one, then Beta(0.2,
    0.2) points (most coordinates near a bound); CMA-ES's first generation is centred on the
    design's best point."""
    from dpctl.falsify.methods import FALSIFY

    n_design = FALSIFY.design_generations
    target = np.r_[np.full(4, 0.9), np.full(4, 0.1)]
    gens = drive("cmaes", 8, 5, 30, lambda x: np.abs(x - target).sum(axis=1), 120)
    design = np.concatenate(gens[:n_design])
    assert [len(g) for g in gens[:n_design]] == [30] * n_design
    assert np.array_equal(design[0], np.ones(8)) and np.array_equal(design[1], np.zeros(8))
    inner = design[2:]
    near_bound = np.minimum(inner, 1.0 - inner) < 0.1
    assert near_bound.mean() > 0.6  # uniform points: 0.2
    assert inner.min() > 0.0 and inner.max() < 1.0  # not corners: interior values too
    best = np.clip(design[int(np.argmin(np.abs(design - target).sum(axis=1)))], 0.05, 0.95)
    cma_mean = gens[n_design].mean(axis=0)
    assert np.abs(cma_mean - best).sum() < np.abs(cma_mean - (1.0 - best)).sum() / 2


def test_cmaes_explores_and_restarts_locally_from_a_better_exploration_point() -> None:
    """After every CMA-ES generation an exploration generation; when one of its points beats
    every point so far, the next CMA-ES generation is a local search around it."""
    from dpctl.falsify.methods import FALSIFY, LOCAL_SIGMA

    n_design = FALSIFY.design_generations
    opt = make_method("cmaes", 6, 2, 10)
    gens: list[np.ndarray] = []

    def evaluate(x: np.ndarray) -> np.ndarray:
        gens.append(np.asarray(x).copy())
        if len(gens) == n_design + 3:
            raise Stop
        values = np.ones(len(x))
        if len(gens) == n_design + 2:  # the first exploration: its 4th point beats all
            values[3] = 0.0
        return values

    with contextlib.suppress(Stop):
        opt.run(evaluate)
    explore, after = gens[n_design + 1], gens[n_design + 2]
    assert len(explore) == 10 and np.minimum(explore, 1 - explore).mean() < 0.2  # near bounds
    point = np.clip(explore[3], 0.05, 0.95)
    assert np.abs(after.mean(axis=0) - point).max() < 2 * LOCAL_SIGMA
    assert after.std(axis=0).mean() < 2 * LOCAL_SIGMA
    assert gens[n_design].std(axis=0).mean() > 2 * LOCAL_SIGMA  # the first start: sigma0 0.5


def test_tuning_cmaes_keeps_its_corner_design_and_does_not_explore() -> None:
    from dpctl.falsify.methods import corner_design

    opt = make_method("cmaes", 5, 4, 8, purpose="tune")
    gens: list[np.ndarray] = []

    def evaluate(x: np.ndarray) -> np.ndarray:
        gens.append(np.asarray(x).copy())
        if len(gens) == 6:
            raise Stop
        return ((np.asarray(x) - 0.3) ** 2).sum(axis=1)

    with contextlib.suppress(Stop):
        opt.run(evaluate)
    assert np.array_equal(gens[0], corner_design(5, 8, 4, 0))
    assert np.array_equal(gens[0][0], np.zeros(5)) and np.array_equal(gens[0][1], np.ones(5))
    # no exploration: every generation after the one of the design is CMA-ES's
    assert opt.generations == len(gens) - 2 == 4  # the sixth raised Stop
    explorer = make_method("cmaes", 5, 4, 8)
    gens.clear()
    with contextlib.suppress(Stop):
        explorer.run(evaluate)
    assert explorer.generations == 2  # design, design, CMA, exploration, CMA, exploration


@pytest.mark.parametrize("method", ["cmaes", "de"])
def test_same_seed_same_result_on_one_and_two_workers(method: str) -> None:
    space = build_problem(falsify_from_text(falsify_text()))
    runs = []
    for workers in (1, 2):
        with BatchEvaluator(workers=workers) as ev:
            runs.append(run_search(space, ev, method=method, budget=20, seed=5, population=6))
    a, b = runs
    assert a.sims == b.sims == 20
    for ra, rb in zip(a.records, b.records, strict=True):
        assert ra["u"] == rb["u"] and ra["margin"] == rb["margin"]
        assert ra["scenario_json"] == rb["scenario_json"]
    assert len({r["margin"] for r in a.records}) > 5  # the candidates differ


def test_counterexample_replays_bit_for_bit_and_fails(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture) -> None:
    f = tmp_path / "f.yaml"
    f.write_text(falsify_text(eps=0.17))
    out = tmp_path / "out"
    assert main(["falsify", str(f), "--out", str(out), "--baseline", "random", "-q"]) == 1
    doc = json.loads((out / "falsify.json").read_text())
    assert doc["counterexample"] and doc["worst"]["identical"]
    assert [r["method"] for r in doc["runs"]] == ["cmaes", "random"]
    table = pq.read_table(out / "evaluations.parquet").to_pylist()
    assert len(table) == 48 and {r["method"] for r in table} == {"cmaes", "random"}
    worst = min((r for r in table if r["method"] == "cmaes"), key=lambda r: r["margin"])
    assert worst["margin"] < 0 and worst["counterexample"]
    assert worst["margin_normalised_eps_m"] == worst["margin"]
    assert len(worst["current__direction_deg"]) == 6 and len(worst["u"]) == 6
    for name in ("convergence.png", "summary.md", "summary.html", "falsify.yaml",
                 "t-worst.yaml", "t-worst.mcap"):
        assert (out / name).stat().st_size > 0, name
    capsys.readouterr()
    js = tmp_path / "run.json"
    assert main(["run", str(out / "t-worst.yaml"), "--no-log", "--json", str(js), "-q"]) == 1
    res = json.loads(js.read_text())["results"][0]
    assert "eps_m" in [c["name"] for c in res["criteria"] if not c["passed"]]
    assert res["metrics"]["eps_after_entry_m"] == worst["eps_after_entry_m"]
    assert res["metrics"]["t_entry_s"] == worst["t_entry_s"]
    assert res["metrics"]["steps"] == worst["steps"]
    # the self-contained definition reruns to the same outcome
    assert main(["falsify", str(out / "falsify.yaml"), "--out", str(tmp_path / "again"),
                 "-q"]) == 1
    again = json.loads((tmp_path / "again" / "falsify.json").read_text())
    assert again["runs"][0]["best_margin"] == doc["runs"][0]["best_margin"]
    # an occupied --out is refused, --force replaces our own output only
    assert main(["falsify", str(f), "--out", str(out), "-q"]) == 2
    other = tmp_path / "other"
    other.mkdir()
    (other / "keep.txt").write_text("mine")
    assert main(["falsify", str(f), "--out", str(other), "--force", "-q"]) == 2
    assert (other / "keep.txt").read_text() == "mine" and len(list(other.iterdir())) == 1


def test_no_counterexample_exits_0_and_until_first_stops_early(tmp_path: Path) -> None:
    f = tmp_path / "f.yaml"
    f.write_text(falsify_text(eps=1.0, search="    budget: 16\n    seed: 1\n"
                              "    population: 8\n    method: random\n"))
    assert main(["falsify", str(f), "--out", str(tmp_path / "a"), "-q"]) == 0
    doc = json.loads((tmp_path / "a" / "falsify.json").read_text())
    assert not doc["counterexample"] and doc["runs"][0]["best_margin"] > 0
    f.write_text(falsify_text(eps=0.16, search="    budget: 400\n    seed: 1\n"
                              "    population: 8\n    method: random\n"))
    assert main(["falsify", str(f), "--out", str(tmp_path / "b"), "--until-first", "-q"]) == 1
    run = json.loads((tmp_path / "b" / "falsify.json").read_text())["runs"][0]
    assert run["simulations"] == 8 * math.ceil(run["first_counterexample_simulations"] / 8)
    assert run["simulations"] < 400


def test_margin_is_continuous_across_the_pass_fail_boundary() -> None:
    """Fig. 7 short, eps = 0.2 m, the current speed stepped by 4 mm/s across the speed at which
    eps fails: the overall margin changes sign where the verdict does, without a jump larger
    than the neighbouring steps'."""
    text = falsify_text(eps=0.2, adversary="    parameters: {current.speed_mps: [0.0, 0.4]}\n")
    space = build_problem(falsify_from_text(text))
    speeds = np.round(np.arange(0.10, 0.30 + 1e-9, 0.004), 6)
    scens = [space.scenario(np.array([v / 0.4]), f"s{i}") for i, v in enumerate(speeds)]
    margins, passed = [], []
    for s, metrics in zip(scens, simulate_many(scens), strict=True):  # named Metrics
        v = evaluate(s, metrics)
        margins.append(objective(judged_of_verdict(v), ["eps_m"]))
        passed.append(not [c for c in v.criteria if c.name == "eps_m" and not c.passed])
    margins_a = np.array(margins)
    assert all(math.isfinite(m) for m in margins)
    flips = [i for i in range(len(speeds) - 1) if passed[i] != passed[i + 1]]
    assert flips, "the family must cross the boundary"
    assert all((m >= 0) == p for m, p in zip(margins, passed, strict=True))
    steps = np.abs(np.diff(margins_a))
    typical = np.median(steps)
    for i in flips:
        assert steps[i] <= max(5 * typical, 0.02), (speeds[i], margins[i], margins[i + 1])


def test_shipped_files_validate_against_the_exported_schemas() -> None:
    import jsonschema
    import yaml

    for kind in ("falsify", "envelope"):
        schema = json.loads((ROOT / "schemas" / f"{kind}.schema.json").read_text())
        jsonschema.Draft202012Validator.check_schema(schema)
        validator = jsonschema.Draft202012Validator(schema)
        files = sorted((ROOT / "scenarios" / kind).glob("*.yaml"))
        assert files
        for p in files:
            data = yaml.safe_load(p.read_text())
            assert not list(validator.iter_errors(data)), p.name
        data[kind]["nonsense"] = 1
        assert list(validator.iter_errors(data))


def test_dask_backend_gives_the_same_search() -> None:
    import distributed  # in the test extra: a missing Dask fails, it does not skip

    space = build_problem(falsify_from_text(falsify_text()))
    with BatchEvaluator(workers=1) as ev:
        inline = run_search(space, ev, method="de", budget=12, seed=2, population=6)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client, \
            BatchEvaluator(workers=2, backend="dask", client=client) as ev:
        dask = run_search(space, ev, method="de", budget=12, seed=2, population=6)
    assert [r["margin"] for r in inline.records] == [r["margin"] for r in dask.records]
    assert [r["u"] for r in inline.records] == [r["u"] for r in dask.records]

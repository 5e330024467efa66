"""The Foxglove-facing topics of every run log, validated against Foxglove's official schemas.

The official JSON Schemas are copied unchanged, with their MIT licence, in
`tests/foxglove-jsonschema/` (from the foxglove/foxglove-sdk repository, schemas/jsonschema/),
so these tests run in a plain clone.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from conftest import PAPER, ROOT
from mcap.reader import make_reader

from dpctl.core import layout as L
from dpctl.log import foxglove as fx
from dpctl.log.writer import write_log
from dpctl.scenario.loader import load_scenario
from dpctl.simulate import simulate
from dpctl.verdict import evaluate

SCHEMA_DIR = ROOT / "tests" / "foxglove-jsonschema"

EXPECTED = {
    "/vehicle/pose": "foxglove.PoseInFrame",
    "/tf": "foxglove.FrameTransform",
    "/vehicle/path": "foxglove.PosesInFrame",
    "/goal": "foxglove.SceneUpdate",
    "/controller/log": "foxglove.Log",
}


def official(name: str) -> dict:
    return json.loads((SCHEMA_DIR / f"{name.removeprefix('foxglove.')}.json").read_text())


@pytest.fixture(scope="module")
def run10(tmp_path_factory):
    """Fig. 10: switches and two sgn flips, so every kind of log message appears."""
    s = load_scenario(PAPER / "fig10.yaml")
    traj = simulate(s)
    verdict = evaluate(s, traj.metrics)
    path = write_log(tmp_path_factory.mktemp("fox") / "fig10.mcap", traj, verdict)
    msgs: dict[str, list] = defaultdict(list)
    schemas = {}
    with open(path, "rb") as fh:
        for schema, channel, message in make_reader(fh, validate_crcs=True).iter_messages():
            msgs[channel.topic].append((message.log_time, json.loads(message.data)))
            schemas[channel.topic] = (schema.name, schema.encoding, channel.message_encoding,
                                      json.loads(schema.data))
    return traj, verdict, msgs, schemas


def sample(items: list, k: int = 25) -> list:
    """A spread of items: first, last, and evenly spaced ones between."""
    if len(items) <= k:
        return items
    idx = np.unique(np.linspace(0, len(items) - 1, k).astype(int))
    return [items[i] for i in idx]


def test_topics_and_schema_names(run10) -> None:
    _, _, msgs, schemas = run10
    for topic, name in EXPECTED.items():
        assert topic in msgs, topic
        assert schemas[topic][:3] == (name, "jsonschema", "json")
        assert schemas[topic][3]["title"] == name


@pytest.mark.parametrize("topic", list(EXPECTED))
def test_messages_validate_against_the_official_schemas(topic: str, run10) -> None:
    _, _, msgs, schemas = run10
    name = EXPECTED[topic]
    ref = official(name)
    jsonschema.Draft202012Validator.check_schema(ref)
    check_ref = jsonschema.Draft202012Validator(ref)
    embedded = schemas[topic][3]
    jsonschema.Draft202012Validator.check_schema(embedded)
    check_own = jsonschema.Draft202012Validator(embedded)
    items = sample(msgs[topic])
    assert items
    for _, m in items:
        errors = [e.message for e in check_ref.iter_errors(m)]
        assert not errors, (topic, errors[:3])
        assert not list(check_own.iter_errors(m))


def test_embedded_schemas_require_what_foxglove_requires() -> None:
    def walk(a: dict, b: dict, where: str) -> None:
        assert set(a.get("required", [])) == set(b.get("required", [])), where
        for k, sub in b.get("properties", {}).items():
            assert k in a.get("properties", {}), f"{where}.{k}"
            mine = a["properties"][k]
            if sub.get("type") == "array" and "items" in sub:
                walk(mine["items"], sub["items"], f"{where}.{k}[]")
            elif sub.get("type") == "object":
                walk(mine, sub, f"{where}.{k}")

    for name, factory in fx.FOXGLOVE_TOPICS.values():
        walk(factory(), official(name), name)


def test_timestamps_equal_log_time(run10) -> None:
    _, _, msgs, _ = run10
    for topic in EXPECTED:
        for log_time, m in msgs[topic]:
            stamps = [m["timestamp"]] if "timestamp" in m else [
                e["timestamp"] for e in m["entities"]]
            for st in stamps:
                assert st["sec"] * 1_000_000_000 + st["nsec"] == log_time, topic


def test_pose_and_tf_follow_the_state(run10) -> None:
    traj, _, msgs, _ = run10
    S = traj.samples
    poses, tfs = msgs["/vehicle/pose"], msgs["/tf"]
    idx = [i for i in range(len(S)) if i % 2 == 0 or i == len(S) - 1]  # 100 Hz log, 50 Hz poses
    assert len(poses) == len(tfs) == len(idx)
    for k in (0, len(idx) // 3, len(idx) - 1):
        i = idx[k]
        t_ns, p = poses[k]
        assert t_ns == fx.log_time_ns(S[i, L.L_T])
        assert p["frame_id"] == "map"
        assert p["pose"]["position"] == {"x": S[i, L.L_X], "y": S[i, L.L_Y], "z": 0.0}
        q = p["pose"]["orientation"]
        assert math.isclose(2 * math.atan2(q["z"], q["w"]), math.remainder(S[i, L.L_PSI],
                            2 * math.pi), abs_tol=1e-12)
        _, tf = tfs[k]
        assert (tf["parent_frame_id"], tf["child_frame_id"]) == ("map", "base_link")
        assert tf["translation"] == p["pose"]["position"]
        assert tf["rotation"] == q
        # the fast templates give exactly what the dict builders give
        assert p == fx.pose_in_frame(t_ns, S[i, L.L_X], S[i, L.L_Y], S[i, L.L_PSI])
        assert tf == fx.frame_transform(t_ns, S[i, L.L_X], S[i, L.L_Y], S[i, L.L_PSI])


def test_path_is_a_decimated_trail(run10) -> None:
    traj, _, msgs, _ = run10
    paths = msgs["/vehicle/path"]
    assert 2 <= len(paths) <= fx.PATH_MAX_MESSAGES + 1
    lengths = [len(m["poses"]) for _, m in paths]
    assert lengths == sorted(lengths) and max(lengths) <= fx.PATH_MAX_POSES + 1
    t_last, last = paths[-1]
    assert t_last == fx.log_time_ns(traj.samples[-1, L.L_T])
    end = last["poses"][-1]["position"]
    assert (end["x"], end["y"]) == (traj.samples[-1, L.L_X], traj.samples[-1, L.L_Y])
    assert last["poses"][0]["position"]["x"] == traj.samples[0, L.L_X]


def test_goal_scene_has_the_ball_and_the_eps_ring(run10) -> None:
    traj, _, msgs, _ = run10
    s = traj.scenario
    (t0, scene), = msgs["/goal"]
    assert t0 == 0
    ents = {e["id"]: e for e in scene["entities"]}
    assert {"goal_ball", "eps_ring", "current"} <= set(ents)
    disc = ents["goal_ball"]["cylinders"][0]
    assert disc["size"]["x"] == disc["size"]["y"] == 2 * s.controller.r0_m
    ring = ents["eps_ring"]["lines"][0]
    assert ring["type"] == 1  # LINE_LOOP
    radii = [math.hypot(p["x"], p["y"]) for p in ring["points"]]
    assert np.allclose(radii, s.eps_m)
    assert all(e["frame_id"] == "map" for e in ents.values())


def test_controller_log_at_every_switch(run10) -> None:
    traj, verdict, msgs, _ = run10
    logs = msgs["/controller/log"]
    m = traj.metrics
    assert len(logs) == 1 + m["switches"] + m["sgn_flips"] + 1
    switches = [x for x in logs if x[1]["message"].startswith("sigma ")]
    assert len(switches) == m["switches"]
    for (t_ns, msg), ev in zip(switches, traj.mode_switches, strict=True):
        assert t_ns == fx.log_time_ns(ev[L.E_T])
        assert msg["message"].startswith(f"sigma {int(ev[L.E_FROM])} -> {int(ev[L.E_TO])}")
        assert msg["level"] == fx.INFO and msg["name"] == fx.LOG_NAME
    flips = [x for x in logs if "flipped" in x[1]["message"]]
    assert len(flips) == m["sgn_flips"] > 0
    assert all(x[1]["level"] == fx.DEBUG for x in flips)
    assert logs[-1][1]["message"].startswith("PASS" if verdict.passed else "FAIL")


def test_state_stays_flat_and_numeric(run10) -> None:
    _, _, msgs, schemas = run10
    for _, m in sample(msgs["/dpctl/state"]):
        assert list(m) == list(L.LOG_FIELDS)
        assert all(isinstance(v, int | float) and not isinstance(v, bool) for v in m.values())
    props = schemas["/dpctl/state"][3]["properties"]
    assert all(p["type"] == "number" for p in props.values())


def test_full_rate_log_keeps_poses_at_50_hz(tmp_path: Path) -> None:
    s = load_scenario(PAPER / "fig4.yaml")
    traj = simulate(s, log_every=1)
    msgs = fx.foxglove_messages(traj, evaluate(s, traj.metrics))
    poses = [t for t, topic, _ in msgs if topic == "/vehicle/pose"]
    assert len(traj.samples) == 20001
    assert len(poses) == 1001 == len([1 for _, topic, _ in msgs if topic == "/tf"])
    assert poses[-1] == fx.log_time_ns(traj.samples[-1, L.L_T])


def test_log_times_at_once_round_as_the_scalar_rule() -> None:
    """The vectorised time base rounds half to even exactly as `round` does, at any size."""
    rng = np.random.default_rng(3)
    ties = [x for x in ((k + 0.5) / 1e9 for k in range(200)) if (x * 1e9) % 1 == 0.5]
    assert len(ties) > 100  # nanosecond ties: k + 0.5 exactly, rounded to the even k
    t = np.concatenate([rng.uniform(0, 1e4, 2000), rng.integers(0, 10**6, 200) * 1e-3,
                        ties, [0.0, 0.25, 1e9, 1.1e12]])
    assert fx.log_times_ns(t) == [int(round(x * 1e9)) for x in t.tolist()]
    assert fx.log_times_ns(ties)[:4] == [0, 2, 2, 4]
    assert all(type(v) is int for v in fx.log_times_ns(t[:5]))


def _greedy_poses(t: list[float]) -> list[int]:
    """The pose rule sample by sample (an independent statement of what _pose_indices finds by
    search)."""
    gap = 1.0 / fx.POSE_MAX_RATE_HZ - 1e-9
    out = [0]
    for i in range(1, len(t)):
        if t[i] - t[out[-1]] >= gap:
            out.append(i)
    return out if out[-1] == len(t) - 1 else [*out, len(t) - 1]


def _greedy_keep(t: list[float], spacing: float) -> list[int]:
    keep, nxt = [], -math.inf
    for i, ti in enumerate(t):
        if ti >= nxt:
            keep.append(i)
            nxt = ti + spacing
    return keep


@pytest.mark.parametrize("kind", ["grid_1khz", "grid_3ms", "irregular", "one", "near_gap"])
def test_pose_and_trail_search_agree_with_the_rule_sample_by_sample(kind: str) -> None:
    """The writer finds the pose and trail samples by search (no Python object per sample of
    a long log); the result equals the rule applied to every sample."""
    rng = np.random.default_rng(7)
    t = {"grid_1khz": np.arange(30_001) * 1e-3, "grid_3ms": np.arange(20_000) * 3e-3,
         "irregular": np.cumsum(rng.exponential(4e-3, 20_000)) - 1e-3,
         "one": np.zeros(1),
         "near_gap": np.cumsum(np.full(5_000, 0.02 - 1e-9))}[kind]
    assert fx._pose_indices(t) == _greedy_poses(t.tolist())
    trails = fx._path_instants(t)
    span = max(float(t[-1] - t[0]), 1e-9)
    keep = _greedy_keep(t.tolist(), max(0.05, span / fx.PATH_MAX_POSES))
    for idx, trail in trails:
        assert trail[:-1] == [k for k in keep if k < idx] or trail == [k for k in keep
                                                                        if k <= idx]
        assert trail[-1] == idx

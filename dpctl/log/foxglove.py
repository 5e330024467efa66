"""Foxglove-facing topics of a run log: JSON messages with Foxglove's well-known schema names.

Every log carries, beside the dpctl topics (flat and numeric, for PlotJuggler):

| topic | schema | what |
|---|---|---|
| /vehicle/pose | foxglove.PoseInFrame | pose in frame `map` at each state sample (<= 50 Hz) |
| /tf | foxglove.FrameTransform | map -> base_link, with every /vehicle/pose |
| /vehicle/path | foxglove.PosesInFrame | the trail so far (decimated), every `path_period` s |
| /goal | foxglove.SceneUpdate | the goal disc B(0, r0), the eps ring, the current arrow |
| /controller/log | foxglove.Log | start, every mode switch and sgn flip, the verdict |

Each message's `timestamp` equals its MCAP log time (nanoseconds of simulation time). The schemas
embedded in the log follow Foxglove's published JSON Schemas (foxglove-sdk, schemas/jsonschema);
the tests validate the messages against those originals.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from typing import Any

import numpy as np

from dpctl.log.schemas import EVENT_COLUMN, FLIP_HEADING, KIND_MODE, REGION_NAMES, STATE_COLUMN
from dpctl.modes import APPROACH, BY_NUMBER

#: columns of a state row, by name (`dpctl.log.schemas.STATE_FIELDS`)
COL_T, COL_X, COL_Y, COL_PSI, COL_SIGMA = (
    STATE_COLUMN[f] for f in ("t", "x", "y", "psi", "sigma"))
#: columns of a kernel event row, by name (`dpctl.log.schemas.EVENT_FIELDS`)
EV_FROM, EV_KIND, EV_LOCATED, EV_POS_ERR, EV_PSI, EV_REGION, EV_T, EV_TO = (
    EVENT_COLUMN[f] for f in ("from", "kind", "located", "pos_err", "psi", "region", "t", "to"))


FRAME_WORLD = "map"
FRAME_BODY = "base_link"
LOG_NAME = "dpctl.controller"
#: foxglove.Log levels
DEBUG, INFO, WARNING, ERROR = 1, 2, 3, 4
#: at most this many poses in one /vehicle/path message, and this many path messages per run
PATH_MAX_POSES = 500
PATH_MAX_MESSAGES = 100
#: /vehicle/pose and /tf at most this often (a full-rate log keeps every step on /dpctl/state)
POSE_MAX_RATE_HZ = 50.0

def log_time_ns(t: float) -> int:
    """Simulation time in seconds to integer nanoseconds: the log's time base."""
    return int(round(t * 1e9))


def log_times_ns(t: np.ndarray) -> list[int]:
    """`log_time_ns` of every time in `t`, at once (np.rint rounds half to even, as round)."""
    return [int(v) for v in np.rint(np.asarray(t, dtype=np.float64) * 1e9).tolist()]


def stamp(t_ns: int) -> dict[str, int]:
    """A foxglove time {sec, nsec} from nanoseconds."""
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


def yaw_quaternion(psi: float) -> dict[str, float]:
    return {"x": 0.0, "y": 0.0, "z": math.sin(0.5 * psi), "w": math.cos(0.5 * psi)}


def _vec(x: float, y: float, z: float = 0.0) -> dict[str, float]:
    return {"x": float(x), "y": float(y), "z": float(z)}


def _pose(x: float, y: float, psi: float = 0.0) -> dict[str, Any]:
    return {"position": _vec(x, y), "orientation": yaw_quaternion(psi)}


def _color(r: float, g: float, b: float, a: float = 1.0) -> dict[str, float]:
    return {"r": r, "g": g, "b": b, "a": a}


# -- messages --------------------------------------------------------------------------------

def pose_in_frame(t_ns: int, x: float, y: float, psi: float) -> dict[str, Any]:
    return {"timestamp": stamp(t_ns), "frame_id": FRAME_WORLD, "pose": _pose(x, y, psi)}


def frame_transform(t_ns: int, x: float, y: float, psi: float) -> dict[str, Any]:
    return {"timestamp": stamp(t_ns), "parent_frame_id": FRAME_WORLD,
            "child_frame_id": FRAME_BODY, "translation": _vec(x, y),
            "rotation": yaw_quaternion(psi)}


def log_message(t_ns: int, level: int, text: str) -> dict[str, Any]:
    return {"timestamp": stamp(t_ns), "level": level, "message": text, "name": LOG_NAME,
            "file": "", "line": 0}


def _circle(radius: float, n: int = 96) -> list[dict[str, float]]:
    return [_vec(radius * math.cos(2 * math.pi * k / n), radius * math.sin(2 * math.pi * k / n))
            for k in range(n)]


def _entity(t_ns: int, eid: str, **prims: Any) -> dict[str, Any]:
    ent: dict[str, Any] = {
        "timestamp": stamp(t_ns), "frame_id": FRAME_WORLD, "id": eid,
        "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": False, "metadata": [],
    }
    for kind in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts",
                 "models"):
        ent[kind] = prims.pop(kind, [])
    ent["metadata"] = prims.pop("metadata", [])
    return ent


def _line_loop(radius: float, color: dict[str, float], thickness: float) -> dict[str, Any]:
    return {"type": 1, "pose": _pose(0.0, 0.0), "thickness": thickness,
            "scale_invariant": True, "points": _circle(radius), "color": color, "colors": [],
            "indices": []}


def _text(x: float, y: float, text: str, color: dict[str, float]) -> dict[str, Any]:
    return {"pose": _pose(x, y), "billboard": True, "font_size": 14.0,
            "scale_invariant": True, "color": color, "text": text}


def goal_scene(t_ns: int, r0: float, eps: float, current: tuple[float, float] | None
               ) -> dict[str, Any]:
    """The goal ball B(0, r0) as a disc, the eps ring, and the nominal current as an arrow."""
    green = _color(0.18, 0.63, 0.17, 0.35)
    ball = _entity(
        t_ns, "goal_ball",
        cylinders=[{"pose": _pose(0.0, 0.0), "size": _vec(2 * r0, 2 * r0, 0.002),
                    "bottom_scale": 1.0, "top_scale": 1.0, "color": green}],
        lines=[_line_loop(r0, _color(0.18, 0.63, 0.17, 1.0), 2.0)],
        texts=[_text(0.0, -r0, f"B(0, r0 = {r0:g} m)", _color(0.18, 0.63, 0.17))],
        metadata=[{"key": "r0_m", "value": repr(r0)}],
    )
    ring = _entity(
        t_ns, "eps_ring", lines=[_line_loop(eps, _color(1.0, 0.5, 0.05, 1.0), 2.0)],
        texts=[_text(0.0, eps, f"eps = {eps:g} m", _color(1.0, 0.5, 0.05))],
        metadata=[{"key": "eps_m", "value": repr(eps)}],
    )
    entities = [ball, ring]
    if current is not None and current[0] > 0:
        speed, beta = current
        length = max(eps, r0)
        x0 = -(eps + 0.5 * length) * math.cos(beta) - 1.4 * eps * math.sin(beta)
        y0 = -(eps + 0.5 * length) * math.sin(beta) + 1.4 * eps * math.cos(beta)
        blue = _color(0.12, 0.47, 0.71, 0.9)
        entities.append(_entity(
            t_ns, "current",
            arrows=[{"pose": _pose(x0, y0, beta), "shaft_length": 0.75 * length,
                     "shaft_diameter": 0.06 * length, "head_length": 0.25 * length,
                     "head_diameter": 0.15 * length, "color": blue}],
            texts=[_text(x0, y0, f"current {speed:g} m/s (nominal)", blue)],
            metadata=[{"key": "speed_mps", "value": repr(speed)},
                      {"key": "direction_rad", "value": repr(beta)}],
        ))
    return {"deletions": [], "entities": entities}


def _switch_text(t: float, ev: np.ndarray) -> tuple[int, str]:
    a, b = int(ev[EV_FROM]), int(ev[EV_TO])
    region = REGION_NAMES[int(ev[EV_REGION])]
    text = (f"sigma {a} -> {b} at t = {t:.6f} s in region {region}: now {BY_NUMBER[b].name}; "
            f"|r| = {ev[EV_POS_ERR]:.4f} m, psi = {math.degrees(ev[EV_PSI]):.2f} deg")
    if ev[EV_LOCATED] < 0.5:
        return WARNING, text + " (not located: Zeno guard, applied at the step end)"
    return INFO, text


def _flip_text(t: float, ev: np.ndarray) -> str:
    which = ("sgn(r . heading)" if ev[EV_KIND] == FLIP_HEADING else "sgn(p . r)")
    return (f"{which} flipped {int(ev[EV_FROM]):+d} -> {int(ev[EV_TO]):+d} at t = {t:.6f} s "
            "(u_rd jumps)")


def _first_at_least(t: np.ndarray, i: int, gap: float) -> int:
    """The first k > i with t[k] - t[i] >= gap (len(t) if none); t increasing. A search on
    t[i] + gap, corrected by the exact difference rule (the sum may round either way)."""
    k = max(i + 1, int(np.searchsorted(t, t[i] + gap, side="left")))
    while k > i + 1 and t[k - 1] - t[i] >= gap:
        k -= 1
    while k < len(t) and t[k] - t[i] < gap:
        k += 1
    return k


def _pose_indices(t: np.ndarray) -> list[int]:
    """Samples (of times `t`) that get a /vehicle/pose and /tf message: at most
    POSE_MAX_RATE_HZ, and the last. Found by search, without a Python object per sample."""
    if len(t) == 0:
        return []
    gap = 1.0 / POSE_MAX_RATE_HZ - 1e-9
    out = [0]
    while (k := _first_at_least(t, out[-1], gap)) < len(t):
        out.append(k)
    if out[-1] != len(t) - 1:
        out.append(len(t) - 1)
    return out


def _path_instants(t: np.ndarray) -> list[tuple[int, list[int]]]:
    """When to publish the trail and which samples (of times `t`) it holds: (sample index,
    trail indices).

    Trail points are at least `spacing` s apart, messages `period` s apart, so a message holds at
    most PATH_MAX_POSES poses and a run at most PATH_MAX_MESSAGES + 1 messages; each trail ends at
    the pose of its own instant.
    """
    if len(t) == 0:
        return []
    span = max(float(t[-1] - t[0]), 1e-9)
    spacing = max(0.05, span / PATH_MAX_POSES)
    period = max(0.5, span / PATH_MAX_MESSAGES)
    keep = [0]  # each kept point: the first sample at least `spacing` after the last kept one
    while (k := max(keep[-1] + 1, int(np.searchsorted(t, t[keep[-1]] + spacing)))) < len(t):
        keep.append(k)
    out: list[tuple[int, list[int]]] = []
    j = 0
    for ti in [*np.arange(t[0], t[-1], period), t[-1]]:
        idx = int(np.searchsorted(t, ti, side="right")) - 1
        while j < len(keep) and keep[j] <= idx:
            j += 1
        if out and out[-1][0] == idx:
            continue
        out.append((idx, keep[:j] if j and keep[j - 1] == idx else [*keep[:j], idx]))
    return out


_POSE_JSON = ('{"position":{"x":%r,"y":%r,"z":0.0},'
              '"orientation":{"x":0.0,"y":0.0,"z":%r,"w":%r}}')
_STAMP_JSON = '{"sec":%d,"nsec":%d}'
#: poses rendered at a time (a full-rate log has many more samples than poses)
POSE_BLOCK = 4096


def _poses(samples: np.ndarray, idx: list[int]) -> list[str]:
    """The pose JSON of the samples `idx`."""
    xs, ys, psis = (samples[idx, c].tolist() for c in (COL_X, COL_Y, COL_PSI))
    return [_POSE_JSON % (x, y, math.sin(0.5 * p), math.cos(0.5 * p))
            for x, y, p in zip(xs, ys, psis, strict=True)]


def _stamp_json(t_ns: int) -> str:
    return _STAMP_JSON % divmod(t_ns, 1_000_000_000)


Message = tuple[int, str, bytes]


def _pose_stream(samples: np.ndarray, pose_at: list[int]) -> Iterator[Message]:
    """/vehicle/pose and /tf of the samples `pose_at`, rendered a block at a time."""
    for b in range(0, len(pose_at), POSE_BLOCK):
        idx = pose_at[b:b + POSE_BLOCK]
        for t_ns, pose in zip(log_times_ns(samples[idx, COL_T]), _poses(samples, idx),
                              strict=True):
            st = _stamp_json(t_ns)
            yield (t_ns, "/vehicle/pose",
                   f'{{"timestamp":{st},"frame_id":"{FRAME_WORLD}","pose":{pose}}}'.encode())
            k = pose.index(',"orientation":')
            tf = (f'{{"timestamp":{st},"parent_frame_id":"{FRAME_WORLD}","child_frame_id":'
                  f'"{FRAME_BODY}","translation":{pose[12:k]},"rotation":{pose[k + 15:-1]}}}')
            yield t_ns, "/tf", tf.encode()


def _path_stream(samples: np.ndarray, trails: list[tuple[int, list[int]]]) -> Iterator[Message]:
    needed = sorted({k for _, trail in trails for k in trail})
    poses = dict(zip(needed, _poses(samples, needed), strict=True))
    for idx, trail in trails:
        t_ns = log_time_ns(float(samples[idx, COL_T]))
        body = ",".join(poses[k] for k in trail)
        yield (t_ns, "/vehicle/path", (
            f'{{"timestamp":{_stamp_json(t_ns)},"frame_id":"{FRAME_WORLD}","poses":[{body}]}}'
        ).encode())


def _json(t_ns: int, topic: str, msg: dict[str, Any]) -> Message:
    return t_ns, topic, json.dumps(msg, separators=(",", ":")).encode()


def _start_messages(traj: Any) -> list[Message]:
    s, samples = traj.scenario, traj.samples
    cur = None if s.current is None else (s.current.speed_mps, s.current_direction_rad)
    known = "known" if s.controller.knows_current else "unknown"
    sigma0 = int(samples[0, COL_SIGMA]) if len(samples) else APPROACH
    return [_json(0, "/goal", goal_scene(0, s.controller.r0_m, s.eps_m, cur)),
            _json(0, "/controller/log", log_message(
                0, INFO, f"start: scenario {s.name}, {known} current, sigma = {sigma0} "
                f"({BY_NUMBER[sigma0].name}), r0 = {s.controller.r0_m:g} m, eps = {s.eps_m:g} m"))]


def event_order(events: np.ndarray) -> list[int]:
    """Indices of the event rows in order of log time (stable: ties keep their order)."""
    t_ns = np.array(log_times_ns(events[:, EV_T]), dtype=np.int64)
    return np.argsort(t_ns, kind="stable").tolist()


def _event_stream(events: np.ndarray) -> Iterator[Message]:
    for i in event_order(events):
        ev = events[i]
        t = float(ev[EV_T])
        t_ns = log_time_ns(t)
        if ev[EV_KIND] == KIND_MODE:
            level, text = _switch_text(t, ev)
        else:
            level, text = DEBUG, _flip_text(t, ev)
        yield _json(t_ns, "/controller/log", log_message(t_ns, level, text))


def _end_message(traj: Any, verdict: Any) -> Message:
    s, m = traj.scenario, traj.metrics
    t_stop = float(m["t_stop_s"])
    t_ns = log_time_ns(float(traj.samples[-1, COL_T])) if len(traj.samples) else 0
    level = ERROR if m["diverged"] else (INFO if verdict.passed else WARNING)
    text = (f"{'PASS' if verdict.passed else 'FAIL'} {s.name} at t = {t_stop:.6g} s"
            + (f" (failed: {', '.join(verdict.failed)})" if verdict.failed else ""))
    return _json(t_ns, "/controller/log", log_message(t_ns, level, text))


def foxglove_streams(traj: Any, verdict: Any) -> list[Iterator[Message]]:
    """The Foxglove-facing messages of a run, (log time ns, topic, JSON bytes), as streams each
    in time order, rendered as they are consumed: merged by time (ties to the earlier stream),
    they give the order of a stable sort of all of them by time.

    The per-sample topics are rendered from templates (the same JSON `json.dumps` would give for
    `pose_in_frame` / `frame_transform` / `poses_in_frame`, several times faster).
    """
    t = traj.samples[:, COL_T]
    return [_pose_stream(traj.samples, _pose_indices(t)),
            _path_stream(traj.samples, _path_instants(t)),
            iter(_start_messages(traj)), _event_stream(traj.events),
            iter([_end_message(traj, verdict)])]


def foxglove_messages(traj: Any, verdict: Any) -> list[Message]:
    """Every Foxglove-facing message of a run (the streams of `foxglove_streams`, one after
    the other)."""
    return [m for stream in foxglove_streams(traj, verdict) for m in stream]


# -- embedded schemas (Foxglove's, as published) ---------------------------------------------

def _time_schema(desc: str) -> dict[str, Any]:
    return {"type": "object", "title": "time", "description": desc, "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}}


def _num_obj(title: str, desc: str, keys: str) -> dict[str, Any]:
    return {"title": title, "description": desc, "type": "object",
            "properties": {k: {"type": "number"} for k in keys}, "required": list(keys)}


def _vec3(desc: str = "Vector in 3D space") -> dict[str, Any]:
    return _num_obj("foxglove.Vector3", desc, "xyz")


def _pose_schema(desc: str = "Pose in 3D space") -> dict[str, Any]:
    return {"title": "foxglove.Pose", "description": desc, "type": "object", "properties": {
        "position": _vec3("Point denoting position in 3D space"),
        "orientation": _num_obj("foxglove.Quaternion", "Quaternion denoting orientation in 3D "
                                "space", "xyzw")}, "required": ["position", "orientation"]}


def _top(title: str, desc: str, props: dict[str, Any]) -> dict[str, Any]:
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": title,
            "description": desc, "type": "object", "properties": props,
            "required": list(props)}


def pose_in_frame_schema() -> dict[str, Any]:
    return _top("foxglove.PoseInFrame", "A timestamped pose for an object or reference frame in "
                "3D space", {"timestamp": _time_schema("Timestamp of pose"),
                             "frame_id": {"type": "string"}, "pose": _pose_schema()})


def frame_transform_schema() -> dict[str, Any]:
    return _top("foxglove.FrameTransform", "A transform between two reference frames in 3D "
                "space", {"timestamp": _time_schema("Timestamp of transform"),
                          "parent_frame_id": {"type": "string"},
                          "child_frame_id": {"type": "string"},
                          "translation": _vec3(),
                          "rotation": _num_obj("foxglove.Quaternion", "Rotation", "xyzw")})


def poses_in_frame_schema() -> dict[str, Any]:
    return _top("foxglove.PosesInFrame", "An array of timestamped poses for an object or "
                "reference frame in 3D space", {
                    "timestamp": _time_schema("Timestamp of pose"),
                    "frame_id": {"type": "string"},
                    "poses": {"type": "array", "items": _pose_schema()}})


def log_schema() -> dict[str, Any]:
    levels = [{"title": n, "const": i} for i, n in enumerate(
        ("UNKNOWN", "DEBUG", "INFO", "WARNING", "ERROR", "FATAL"))]
    return _top("foxglove.Log", "A log message", {
        "timestamp": _time_schema("Timestamp of log message"),
        "level": {"title": "foxglove.LogLevel", "oneOf": levels},
        "message": {"type": "string"}, "name": {"type": "string"},
        "file": {"type": "string"}, "line": {"type": "integer", "minimum": 0}})


def scene_update_schema() -> dict[str, Any]:
    def arr(item: dict[str, Any]) -> dict[str, Any]:
        return {"type": "array", "items": item}

    def prim(title: str, props: dict[str, Any]) -> dict[str, Any]:
        return {"title": title, "type": "object", "properties": props, "required": list(props)}

    point = _num_obj("foxglove.Point3", "A point representing a position in 3D space", "xyz")
    color = _num_obj("foxglove.Color", "A color in RGBA format", "rgba")
    pose = _pose_schema()
    num = {"type": "number"}
    boolean = {"type": "boolean"}
    entity = prim("foxglove.SceneEntity", {
        "timestamp": _time_schema("Timestamp of the entity"),
        "frame_id": {"type": "string"}, "id": {"type": "string"},
        "lifetime": {"type": "object", "title": "duration", "properties": {
            "sec": {"type": "integer"},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}},
        "frame_locked": boolean,
        "metadata": arr(prim("foxglove.KeyValuePair", {"key": {"type": "string"},
                                                       "value": {"type": "string"}})),
        "arrows": arr(prim("foxglove.ArrowPrimitive", {
            "pose": pose, "shaft_length": num, "shaft_diameter": num, "head_length": num,
            "head_diameter": num, "color": color})),
        "cubes": arr(prim("foxglove.CubePrimitive", {"pose": pose, "size": _vec3(),
                                                     "color": color})),
        "spheres": arr(prim("foxglove.SpherePrimitive", {"pose": pose, "size": _vec3(),
                                                         "color": color})),
        "cylinders": arr(prim("foxglove.CylinderPrimitive", {
            "pose": pose, "size": _vec3(), "bottom_scale": num, "top_scale": num,
            "color": color})),
        "lines": arr(prim("foxglove.LinePrimitive", {
            "type": {"title": "foxglove.LineType", "oneOf": [
                {"title": "LINE_STRIP", "const": 0}, {"title": "LINE_LOOP", "const": 1},
                {"title": "LINE_LIST", "const": 2}]},
            "pose": pose, "thickness": num, "scale_invariant": boolean,
            "points": arr(point), "color": color, "colors": arr(color),
            "indices": arr({"type": "integer", "minimum": 0})})),
        "triangles": arr(prim("foxglove.TriangleListPrimitive", {
            "pose": pose, "points": arr(point), "color": color, "colors": arr(color),
            "indices": arr({"type": "integer", "minimum": 0})})),
        "texts": arr(prim("foxglove.TextPrimitive", {
            "pose": pose, "billboard": boolean, "font_size": num, "scale_invariant": boolean,
            "color": color, "text": {"type": "string"}})),
        "models": arr(prim("foxglove.ModelPrimitive", {
            "pose": pose, "scale": _vec3(), "color": color, "override_color": boolean,
            "url": {"type": "string"}, "media_type": {"type": "string"},
            "data": {"type": "string", "contentEncoding": "base64"}})),
    })
    deletion = prim("foxglove.SceneEntityDeletion", {
        "timestamp": _time_schema("Timestamp of the deletion"),
        "type": {"title": "foxglove.SceneEntityDeletionType", "oneOf": [
            {"title": "MATCHING_ID", "const": 0}, {"title": "ALL", "const": 1}]},
        "id": {"type": "string"}})
    return _top("foxglove.SceneUpdate", "An update to the entities displayed in a 3D scene",
                {"deletions": arr(deletion), "entities": arr(entity)})


#: topic -> (schema name, schema factory)
FOXGLOVE_TOPICS = {
    "/vehicle/pose": ("foxglove.PoseInFrame", pose_in_frame_schema),
    "/tf": ("foxglove.FrameTransform", frame_transform_schema),
    "/vehicle/path": ("foxglove.PosesInFrame", poses_in_frame_schema),
    "/goal": ("foxglove.SceneUpdate", scene_update_schema),
    "/controller/log": ("foxglove.Log", log_schema),
}

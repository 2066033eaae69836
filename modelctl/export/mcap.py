"""A run folder as MCAP: ``modelctl export RUN_DIR --mcap``, for Foxglove and the MCAP tools.

Channels (JSON messages, each with a JSON schema), one message per cycle unless said:

- ``/joints`` (``modelctl.Joints``): the master's joints and buttons, the strategy's, the
  smoothed, the sent and the measured configuration (rad or m, URDF joint order);
- ``/verdict`` (``modelctl.Verdict``): the guard's verdict and whether the arm was engaged;
- ``/margins`` (``modelctl.Margins``): every guard rule's margin (m or rad; null while
  the deadman is released);
- ``/tip`` (``modelctl.Point``): the measured cutter tip (m, base frame);
- ``/tf`` (``foxglove.FrameTransforms``): every link's pose in ``world`` at the measured
  configuration (forward kinematics of the URDF), which Foxglove's 3D panel reads;
- ``/events`` (``modelctl.Event``): one message per event of ``events.json``.

Log time is the run's loop time, offset by the start time in the run folder's name
(``<YYYYmmdd-HHMMSS>-…``, UTC as written) when it has one, else from 0. ``cycles.csv``
stays the primary log (pandas); this file is derived from it.
"""

from __future__ import annotations

import calendar
import contextlib
import json
import math
import os
import re
import time
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from modelctl.loop.teleop import STATUS_NAMES
from modelctl.model import RobotModel, forward
from modelctl.view.record import RunRecord

PER_CYCLE = ("/joints", "/verdict", "/margins", "/tip", "/tf")

_NUMBERS = {"type": "array", "items": {"type": "number"}}
_NUMBER_OR_NULL = {"type": ["number", "null"]}
_VEC3 = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"},
         "required": list("xyz")}


def _schemas(rules: tuple[str, ...]) -> dict[str, tuple[str, dict[str, Any]]]:
    time_schema = {"type": "object", "properties": {"sec": {"type": "integer"},
                                                   "nsec": {"type": "integer"}}}
    return {
        "/joints": ("modelctl.Joints", {
            "type": "object", "title": "modelctl.Joints",
            "properties": {"t": {"type": "number"}, "names": {"type": "array",
                                                               "items": {"type": "string"}},
                           "master": _NUMBERS, "buttons": {"type": "integer"},
                           "strategy": _NUMBERS, "smoothed": _NUMBERS, "sent": _NUMBERS,
                           "measured": _NUMBERS},
            "required": ["t", "sent", "measured"]}),
        "/verdict": ("modelctl.Verdict", {
            "type": "object", "title": "modelctl.Verdict",
            "properties": {"t": {"type": "number"},
                           "status": {"type": "string", "enum": list(STATUS_NAMES)},
                           "engaged": {"type": "boolean"}},
            "required": ["t", "status", "engaged"]}),
        "/margins": ("modelctl.Margins", {
            "type": "object", "title": "modelctl.Margins",
            "properties": {"t": {"type": "number"},
                           **{r: _NUMBER_OR_NULL for r in rules}},
            "required": ["t"]}),
        "/tip": ("modelctl.Point", {
            "type": "object", "title": "modelctl.Point",
            "properties": {"t": {"type": "number"}, **_VEC3["properties"]},
            "required": ["t", "x", "y", "z"]}),
        "/tf": ("foxglove.FrameTransforms", {
            "type": "object", "title": "foxglove.FrameTransforms",
            "properties": {"transforms": {"type": "array", "items": {
                "type": "object",
                "properties": {"timestamp": time_schema,
                               "parent_frame_id": {"type": "string"},
                               "child_frame_id": {"type": "string"},
                               "translation": _VEC3,
                               "rotation": {"type": "object", "properties": {
                                   k: {"type": "number"} for k in "xyzw"}}}}}},
            "required": ["transforms"]}),
        "/events": ("modelctl.Event", {
            "type": "object", "title": "modelctl.Event",
            "properties": {"t": {"type": "number"}, "event": {"type": "string"}},
            "required": ["t", "event"]}),
    }


def start_time_ns(folder: Path) -> int:
    """The start time in the run folder's name (``YYYYmmdd-HHMMSS``), ns; 0 without one."""
    m = re.match(r"(\d{8}-\d{6})", folder.name)
    if not m:
        return 0
    try:
        return calendar.timegm(time.strptime(m.group(1), "%Y%m%d-%H%M%S")) * 10**9
    except ValueError:
        return 0


def _links(model: RobotModel) -> list[tuple[int, str]]:
    return [(k, f.name) for k, f in enumerate(model.pin.frames)
            if f.type == pin.FrameType.BODY]


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def export_mcap(record: RunRecord, model: RobotModel, out: Path) -> dict[str, int]:
    """Write ``record`` to ``out`` (atomically); return the message count per channel."""
    from mcap.writer import CompressionType, Writer

    meas = record.group("measured_q")
    if meas.shape[1] != model.nv:
        from modelctl.errors import InputError

        raise InputError(f"{record.folder}: the run has {meas.shape[1]} joints, the URDF "
                         f"{model.urdf.path} {model.nv}; give the run's --urdf")
    groups = {k: record.group(p) for k, p in (("master", "master_j"), ("strategy", "strategy_q"),
                                              ("smoothed", "smoothed_q"), ("sent", "sent_q"))}
    rules = record.rule_names
    margins = record.margins
    tip = record.tip
    buttons = record.data.get("buttons", np.zeros(record.cycles))
    engaged = record.data["engaged"]
    t0 = start_time_ns(record.folder)
    ws = model.workspace()
    links = _links(model)
    names = list(model.joint_names)
    counts = dict.fromkeys((*PER_CYCLE, "/events"), 0)
    tmp = out.with_name(out.name + ".tmp")
    try:
        with tmp.open("wb") as fh:
            w = Writer(fh, compression=CompressionType.ZSTD)
            w.start(profile="", library="modelctl")
            channels = {}
            for topic, (name, schema) in _schemas(rules).items():
                sid = w.register_schema(name=name, encoding="jsonschema",
                                        data=json.dumps(schema).encode())
                channels[topic] = w.register_channel(topic=topic, message_encoding="json",
                                                     schema_id=sid)

            def put(topic: str, ns: int, msg: dict[str, Any]) -> None:
                w.add_message(channel_id=channels[topic], log_time=ns, publish_time=ns,
                              sequence=counts[topic],
                              data=json.dumps(msg, allow_nan=False).encode())
                counts[topic] += 1

            for k in range(record.cycles):
                t = float(record.t[k])
                ns = t0 + round(t * 1e9)
                stamp = {"sec": ns // 10**9, "nsec": ns % 10**9}
                put("/joints", ns, {"t": t, "names": names, "buttons": int(buttons[k]),
                                    **{g: [_num(x) for x in v[k]] for g, v in groups.items()},
                                    "measured": [float(x) for x in meas[k]]})
                put("/verdict", ns, {"t": t, "status": STATUS_NAMES[record.status[k]],
                                     "engaged": bool(engaged[k] > 0.5)})
                put("/margins", ns, {"t": t, **{r: _num(m) for r, m in
                                                zip(rules, margins[k], strict=True)}})
                put("/tip", ns, {"t": t, "x": float(tip[k, 0]), "y": float(tip[k, 1]),
                                 "z": float(tip[k, 2])})
                forward(model, ws, meas[k])
                tfs = []
                for fid, link in links:
                    M = ws.data.oMf[fid]
                    x, y, z, qw = pin.Quaternion(M.rotation).coeffs()
                    p = M.translation
                    tfs.append({"timestamp": stamp, "parent_frame_id": "world",
                                "child_frame_id": link,
                                "translation": {"x": float(p[0]), "y": float(p[1]),
                                                "z": float(p[2])},
                                "rotation": {"x": float(x), "y": float(y), "z": float(z),
                                             "w": float(qw)}})
                put("/tf", ns, {"transforms": tfs})
            for e in record.events:
                ns = t0 + round(float(e["t"]) * 1e9)
                put("/events", ns, e)
            w.finish()
        os.replace(tmp, out)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    return counts

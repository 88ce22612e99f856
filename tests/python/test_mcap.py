"""`excav run --mcap` read back with the Python `mcap` reader, as Foxglove would.

Every `foxglove.*` message is validated against Foxglove's published JSON
schemas (from ../shared/foxglove-schemas, `$ref`s among those files resolved),
every other message against the schema stored in the file itself; the flat
channels must equal the CSV written by the same run, at the log time of the
row. A run that fails must leave neither the MCAP nor its temporary. The CLI
and Python (`Run.write_mcap`, from the wheel under test) write the same log.

Needs the release (or debug) binary: `cargo build --release -p excav-cli`
(tests/all.sh does).
"""

from __future__ import annotations

import csv
import datetime
import json
import os
import subprocess
from pathlib import Path

import jsonschema
import pytest
from mcap.reader import make_reader
from referencing import Registry, Resource

from conftest import _find_binary
from referencing.jsonschema import DRAFT202012

ROOT = Path(__file__).resolve().parents[2]

CHANNELS = {
    "/joints": "excav.Joints",
    "/tip": "excav.Tip",
    "/soil": "excav.Soil",
    "/controller": "excav.Controller",
    "/tf": "foxglove.FrameTransforms",
    "/scene": "foxglove.SceneUpdate",
}

EVERY = 10
# A short paper-moving dig (enters the soil within the first second).
SHORT = ["--set", "path.duration=3", "--set", "path.hold=0.5"]


def _binary() -> Path:
    # Unlike the conftest fixture (which skips), the MCAP checks must run.
    p = _find_binary()
    if p is None:
        pytest.fail("no excav binary: run `cargo build --release -p excav-cli` or set EXCAV_BIN")
    return p


def _schema_dir() -> Path:
    shared = Path(os.environ.get("EXCAV_SHARED", ROOT.parent / "shared"))
    d = shared / "foxglove-schemas"
    if not d.is_dir():
        pytest.skip(f"Foxglove's published schemas not found at {d} (set EXCAV_SHARED)")
    return d


def _run(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    p = subprocess.run(
        [str(_binary()), "run", *args], capture_output=True, text=True, timeout=300
    )
    if check:
        assert p.returncode == 0, p.stderr
    return p


@pytest.fixture(scope="module")
def dig(tmp_path_factory: pytest.TempPathFactory) -> dict:
    d = tmp_path_factory.mktemp("mcap")
    mcap_path, csv_path = d / "dig.mcap", d / "dig.csv"
    _run(
        "--controller", "compliance", *SHORT,
        "--mcap", str(mcap_path), "--mcap-every", str(EVERY),
        "--csv", str(csv_path), "--every", str(EVERY),
    )
    assert sorted(p.name for p in d.iterdir()) == ["dig.csv", "dig.csv.meta", "dig.mcap"]
    with open(csv_path, newline="") as f:
        rows = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]
    messages: dict[str, list] = {t: [] for t in CHANNELS}
    with open(mcap_path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        for schema, channel, msg in reader.iter_messages(log_time_order=False):
            messages[channel.topic].append((schema, channel, msg, json.loads(msg.data)))
    return {"summary": summary, "metadata": metadata, "messages": messages, "rows": rows}


def _published_validators() -> dict[str, jsonschema.protocols.Validator]:
    """One validator per Foxglove schema file, `$ref`s resolved among the files."""
    d = _schema_dir()
    schemas = {p.name: json.loads(p.read_text()) for p in sorted(d.glob("*.json"))}
    resources = []
    for name, s in schemas.items():
        r = Resource.from_contents(s, default_specification=DRAFT202012)
        resources.append((name, r))
        if "$id" in s:
            resources.append((s["$id"], r))
    registry = Registry().with_resources(resources)
    out = {}
    for name, s in schemas.items():
        cls = jsonschema.validators.validator_for(s, default=jsonschema.Draft202012Validator)
        cls.check_schema(s)
        out[s.get("title", name)] = cls(s, registry=registry)
    return out


def test_every_channel_present_with_its_schema(dig: dict) -> None:
    s = dig["summary"]
    found = {c.topic: s.schemas[c.schema_id].name for c in s.channels.values()}
    assert found == CHANNELS
    for c in s.channels.values():
        assert c.message_encoding == "json"
        assert s.schemas[c.schema_id].encoding == "jsonschema"
    n = len(dig["rows"])
    assert n == 3500 // EVERY + 1
    assert {c.topic: s.statistics.channel_message_counts[c.id] for c in s.channels.values()} == {
        t: n for t in CHANNELS
    }
    assert {ci.compression for ci in s.chunk_indexes} == {"zstd"}


def test_foxglove_messages_validate_against_the_published_schemas(dig: dict) -> None:
    validators = _published_validators()
    for topic, name in CHANNELS.items():
        if not name.startswith("foxglove."):
            continue
        v = validators[name]
        msgs = dig["messages"][topic]
        assert msgs, topic
        for _, _, msg, obj in msgs:
            errors = sorted(v.iter_errors(obj), key=lambda e: list(e.path))
            assert not errors, (
                f"{topic} at {msg.log_time} ns: {errors[0].message} at {list(errors[0].path)}"
            )


def test_every_message_validates_against_its_stored_schema(dig: dict) -> None:
    for topic, msgs in dig["messages"].items():
        schema = json.loads(msgs[0][0].data)
        assert schema["title"] == CHANNELS[topic]
        cls = jsonschema.validators.validator_for(schema, default=jsonschema.Draft202012Validator)
        cls.check_schema(schema)
        v = cls(schema)
        for _, _, msg, obj in msgs:
            v.validate(obj)


def test_flat_channels_equal_the_csv_at_the_row_time(dig: dict) -> None:
    rows = dig["rows"]
    seen = set()
    for topic, msgs in dig["messages"].items():
        assert len(msgs) == len(rows), topic
        for k, ((_, _, msg, obj), row) in enumerate(zip(msgs, rows)):
            t_ns = round(row["t_s"] * 1e9)
            assert msg.log_time == msg.publish_time == t_ns, (topic, k)
            if not CHANNELS[topic].startswith("excav."):
                continue
            for key, value in obj.items():
                assert isinstance(value, (int, float)), (topic, key)
                assert float(value) == row[key], (topic, key, k)
                seen.add(key)
    assert seen == set(rows[0]), "the flat channels carry every CSV column"
    assert any(r["in_soil"] == 1.0 for r in rows), "the dig reaches soil"


def _rotate(q: dict, v: tuple[float, float, float]) -> tuple[float, float, float]:
    """v rotated by the unit quaternion q: v + 2w(u x v) + 2u x (u x v)."""
    u = (q["x"], q["y"], q["z"])
    w = q["w"]

    def cross(a, b):
        return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])

    c = cross(u, v)
    cc = cross(u, c)
    return tuple(v[i] + 2 * w * c[i] + 2 * cc[i] for i in range(3))


def _compose(a: dict, b: dict) -> dict:
    """The quaternion product a * b."""
    return {
        "w": a["w"] * b["w"] - a["x"] * b["x"] - a["y"] * b["y"] - a["z"] * b["z"],
        "x": a["w"] * b["x"] + a["x"] * b["w"] + a["y"] * b["z"] - a["z"] * b["y"],
        "y": a["w"] * b["y"] - a["x"] * b["z"] + a["y"] * b["w"] + a["z"] * b["x"],
        "z": a["w"] * b["z"] + a["x"] * b["y"] - a["y"] * b["x"] + a["z"] * b["w"],
    }


def test_tip_frame_lands_on_the_logged_tip(dig: dict) -> None:
    # Chaining the /tf transforms from world to tip must put the tip frame at
    # (tip_x, 0, tip_y): the sim plane is the world x-z plane, z up.
    for (_, _, _, tf), (_, _, _, tip) in zip(dig["messages"]["/tf"], dig["messages"]["/tip"]):
        rot = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
        origin = (0.0, 0.0, 0.0)
        for t in tf["transforms"]:
            tr = t["translation"]
            d = _rotate(rot, (tr["x"], tr["y"], tr["z"]))
            origin = tuple(o + di for o, di in zip(origin, d))
            rot = _compose(rot, t["rotation"])
        assert origin == pytest.approx((tip["tip_x"], 0.0, tip["tip_y"]), abs=1e-12)


def test_scene_and_frames_follow_the_arm(dig: dict) -> None:
    tf = dig["messages"]["/tf"]
    chain = [(t["parent_frame_id"], t["child_frame_id"]) for t in tf[0][3]["transforms"]]
    assert chain == [
        ("world", "base"),
        ("base", "boom"),
        ("boom", "stick"),
        ("stick", "bucket"),
        ("bucket", "tip"),
    ]
    for (_, _, msg, obj), (_, _, _, scene) in zip(tf, dig["messages"]["/scene"]):
        for t in obj["transforms"]:
            assert t["timestamp"]["sec"] * 10**9 + t["timestamp"]["nsec"] == msg.log_time
        ids = [e["id"] for e in scene["entities"]]
        assert ids == ["ground", "desired_path", "links", "bucket", "setpoint", "command", "force"]
    # The link polyline ends at the wrist; the bucket frame is locked to the tf.
    _, _, _, scene = dig["messages"]["/scene"][-1]
    bucket = next(e for e in scene["entities"] if e["id"] == "bucket")
    assert bucket["frame_id"] == "bucket" and bucket["frame_locked"] is True


def test_provenance_metadata(dig: dict) -> None:
    meta = dig["metadata"]["excav"]
    assert "--mcap" in meta["command"]
    assert meta["controller"] == "compliance"
    assert meta["mcap_every"] == str(EVERY)
    assert "path.duration = 3" in meta["scenario"]
    # The stored scenario is a scenario file: `excav run --scenario FILE` reads it.
    assert "control.controller = compliance" in meta["scenario"]


def test_failed_run_leaves_no_mcap(tmp_path: Path) -> None:
    out = tmp_path / "fail.mcap"
    # tau_f below the stability bound: the loop rings up mid-dig (exit 1).
    p = _run("--set", "control.compliance.tau_f=0.02", "--mcap", str(out), "--mcap-every", "1",
             check=False)
    assert p.returncode == 1, p.stderr
    assert list(tmp_path.iterdir()) == []


def test_bad_mcap_every_is_a_usage_error(tmp_path: Path) -> None:
    p = _run("--mcap", str(tmp_path / "x.mcap"), "--mcap-every", "0", check=False)
    assert p.returncode == 2 and "--mcap-every" in p.stderr
    assert list(tmp_path.iterdir()) == []


def _messages(path: Path) -> tuple[list[tuple], dict[str, dict[str, str]]]:
    """Every message as (topic, schema, sequence, log_time, publish_time, data
    bytes), in file order, and the metadata records by name."""
    with open(path, "rb") as f:
        r = make_reader(f)
        msgs = [
            (c.topic, s.name if s else None, m.sequence, m.log_time, m.publish_time, bytes(m.data))
            for s, c, m in r.iter_messages(log_time_order=False)
        ]
        f.seek(0)
        meta = {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}
    return msgs, meta


BUILTINS = ["paper-moving", "paper-fixed", "layered-rock", "two-pass", "dig-cycle"]


@pytest.mark.parametrize("name", BUILTINS)
def test_cli_and_python_logs_are_the_same(name: str, tmp_path: Path) -> None:
    """`excav run --mcap` and Python's `Run.write_mcap` log the same dig with
    the same messages, byte for byte, and the same metadata but the command
    line (which names the tool that wrote it). The two-pass dig's scene holds
    the carved surface (the CLI's recorder once dropped it)."""
    import excav  # the wheel under test

    every, start = 50, "2026-12-18T09:00:00Z"
    cli, py = tmp_path / "cli.mcap", tmp_path / "py.mcap"
    _run("--scenario", name, "--controller", "pd", "--mcap", str(cli), "--mcap-every", str(every),
         "--mcap-start", start)
    run = excav.simulate(excav.Scenario.builtin(name), controller="pd", every=every)
    run.write_mcap(py, every=every, start=start)
    (m_cli, meta_cli), (m_py, meta_py) = _messages(cli), _messages(py)
    assert len(m_cli) == len(m_py) > 0
    for a, b in zip(m_cli, m_py):
        assert a == b, f"{a[:5]} != {b[:5]}"
    assert meta_cli["excav"].pop("command") != meta_py["excav"].pop("command")
    assert meta_cli == meta_py
    # The start time: t = 0 is logged at 2026-12-18T09:00:00Z (Python's calendar).
    t0 = int(datetime.datetime(2026, 12, 18, 9, tzinfo=datetime.timezone.utc).timestamp()) * 10**9
    assert m_cli[0][3] == t0 and meta_cli["excav"]["mcap_start_ns"] == str(t0)
    scene = [json.loads(m[5]) for m in m_cli if m[0] == "/scene"]
    assert scene[0]["entities"][0]["timestamp"] == {"sec": t0 // 10**9, "nsec": 0}
    if name == "dig-cycle":
        # The desired path drawn as it is: the polyline through its waypoints.
        path = next(e for e in scene[0]["entities"] if e["id"] == "desired_path")
        drawn = [(p["x"], p["y"], p["z"]) for p in path["lines"][0]["points"]]
        w = excav.Scenario.builtin(name).get("path.waypoints")
        assert drawn == [(w[i + 1], 0.0, w[i + 2]) for i in range(0, len(w), 4)]
    carved = [e for s in scene for e in s["entities"] if e["id"] == "carved_surface"]
    if name == "two-pass":
        # Drawn once the first pass has carved; later it lies deeper than at first.
        assert carved, "no carved surface in the two-pass scene"
        lowest = [min(p["z"] for p in e["lines"][0]["points"]) for e in carved]
        assert lowest[-1] < lowest[0] - 0.05, (lowest[0], lowest[-1])
    else:
        assert not carved


@pytest.mark.parametrize("bad", ["yesterday", "1969-12-31T23:59:59Z", "-1", "2023-02-29T00:00:00Z"])
def test_bad_mcap_start_is_a_usage_error(bad: str, tmp_path: Path) -> None:
    p = _run("--mcap", str(tmp_path / "x.mcap"), "--mcap-start", bad, check=False)
    assert p.returncode == 2 and "--mcap-start" in p.stderr and "Unix seconds" in p.stderr
    assert list(tmp_path.iterdir()) == []


def test_python_start_accepts_numbers_and_refuses_other_types(tmp_path: Path) -> None:
    import excav

    run = excav.simulate(excav.Scenario.builtin("paper-moving"), controller="pd", every=1000)
    run.write_mcap(tmp_path / "a.mcap", every=1000, start=1765000000)
    run.write_mcap(tmp_path / "b.mcap", every=1000, start=1765000000.5)
    (ma, _), (mb, _) = _messages(tmp_path / "a.mcap"), _messages(tmp_path / "b.mcap")
    assert ma[0][3] == 1765000000 * 10**9 and mb[0][3] == 1765000000 * 10**9 + 500_000_000
    for bad, err in [(True, TypeError), ([1], TypeError), (-1.0, excav.ParameterError),
                     (float("nan"), excav.ParameterError), ("1970-13-01T00:00:00Z", excav.ParameterError)]:
        with pytest.raises(err, match="start"):
            run.write_mcap(tmp_path / "c.mcap", start=bad)
    assert not (tmp_path / "c.mcap").exists()

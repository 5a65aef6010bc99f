"""Reading hop and running logs from ROS bags (ROS 1 ``.bag``, ROS 2 sqlite3 or MCAP).

A bag is turned into the same arrays a CSV log gives (sample times and heights; for a
running log ``y``, ``z``, ``theta`` and optionally ``tau``, ``rho``, ``contact``), which
then go through :meth:`HopLog.from_arrays <slipcas.identification.HopLog.from_arrays>` or
:meth:`RunLog.from_arrays <slipcas.identification.running.RunLog.from_arrays>`: units,
``counts_per_m`` and ``height_offset`` apply exactly as for CSV logs.  Reading needs the
optional dependency ``rosbags`` (``pip install 'slipcas[ros]'``; pure Python, no ROS
install).

What is a bag
    A file ending in ``.bag`` (ROS 1), ``.db3`` or ``.mcap`` (one ROS 2 storage file), or
    a ROS 2 bag folder (the folder holding ``metadata.yaml``).

Field paths
    A field is named by its path in the message, attributes joined by dots:
    ``data`` (``std_msgs/Float64``), ``pose.position.z``
    (``geometry_msgs/PoseStamped``), ``point.z``.  An element of an array field is picked
    by its index, ``position[0]``, or by name, ``position[hip]``: the index at which the
    message's ``name`` array holds ``hip`` (``sensor_msgs/JointState``: ``position[hip]``,
    ``velocity[hip]``, ``effort[hip]``; looked up in every message, so the order of the
    joints may change).  The path may start with the message type, which is then checked:
    ``std_msgs/Float64.data`` or ``std_msgs/msg/Float64.data``.

Stamps
    ``stamp="header"``: the message's ``header.stamp``; ``stamp="receive"``: the time the
    recorder received the message (the bag's own time stamp).  Default: the header when
    the message type has one, else the receive time.  Times are returned in seconds from
    the first sample (the epoch stamp of that sample, in ns, is ``meta["t0_ns"]``): epoch
    seconds as a double would round to 0.2 us.

Several topics (running logs)
    Each quantity is ``"PATH"`` (a field of the default ``topic``) or ``"/topic:PATH"``.
    The samples are those of the height (``z``) topic.  Quantities on other topics are
    linearly interpolated onto the height topic's stamps (the contact flag holds its last
    value instead: it is 0 or 1); height samples outside the time span of any other topic
    are dropped, never extrapolated (``meta["dropped"]`` counts them), and a gap in another
    topic longer than :data:`MAX_GAP_PERIODS` of its median periods around a height sample
    is an error, not an interpolation.

Every problem raises the error class of the log (:class:`~slipcas.identification.HopLogError`
or :class:`~slipcas.identification.RunLogError`) naming the bag and the reason: a missing
topic lists the bag's topics with their types, a missing field lists the message's
numeric fields, and a non-numeric field, an unknown message type, a truncated, damaged or
unindexed bag and a topic without messages each say so.  Errors about one sample name its
1-based message number on the topic as ``sample``.
"""
from __future__ import annotations

import dataclasses
import re
from pathlib import Path
from typing import Any, Mapping, Union

import numpy as np

from slipcas.errors import SlipcasError

__all__ = ["is_bag", "read_bag_series", "read_bag_hop_log", "read_bag_run_log", "parse_field",
           "BAG_SUFFIXES", "STAMPS", "MAX_GAP_PERIODS"]

PathLike = Union[str, Path]

#: File endings read as bags (ROS 1, ROS 2 sqlite3, ROS 2 MCAP).
BAG_SUFFIXES = (".bag", ".db3", ".mcap")
#: Where sample times come from.
STAMPS = ("header", "receive")
#: A gap in an interpolated topic longer than this many of its median periods is an error.
MAX_GAP_PERIODS = 5.0

_STEP = re.compile(r"\.?([A-Za-z_][A-Za-z0-9_]*)|\[([^\[\]]+)\]")


def is_bag(path: PathLike) -> bool:
    """Whether ``path`` names a ROS bag (by its ending, or a folder with ``metadata.yaml``)."""
    p = Path(path)
    return p.suffix.lower() in BAG_SUFFIXES or (p.is_dir() and (p / "metadata.yaml").is_file())


def _bag_kind(p: Path) -> str:
    if p.suffix.lower() == ".bag":
        return "ROS 1 bag"
    if p.suffix.lower() == ".mcap":
        return "ROS 2 bag (MCAP)"
    if p.suffix.lower() == ".db3":
        return "ROS 2 bag (sqlite3)"
    storages = {f.suffix for f in p.glob("*")} if p.is_dir() else set()
    return "ROS 2 bag (MCAP)" if ".mcap" in storages else "ROS 2 bag (sqlite3)"


# ------------------------------------------------------------------ field paths
def parse_field(path_text: str) -> tuple[str | None, list[tuple[str, Any]]]:
    """``"[TYPE.]a.b[3].c[name]"`` -> ``(TYPE or None, steps)``; steps are ``("attr", a)``,
    ``("index", 3)`` or ``("name", "name")``.  Raises ``ValueError`` naming the path."""
    text = str(path_text).strip()
    msgtype = None
    if "/" in text:  # a type prefix: pkg/Type.path or pkg/msg/Type.path
        head, sep, rest = text.partition(".")
        if not sep or not re.fullmatch(r"[A-Za-z0-9_]+(/msg)?/[A-Za-z0-9_]+", head):
            raise ValueError(f"field {path_text!r}: expected [pkg/Type.]path such as "
                             f"'std_msgs/Float64.data' or 'pose.position.z'")
        msgtype, text = head, rest
    steps: list[tuple[str, Any]] = []
    pos = 0
    while pos < len(text):
        mt = _STEP.match(text, pos)
        if not mt or (mt.group(1) and pos == 0 and text[0] == "."):
            raise ValueError(f"field {path_text!r}: cannot read {text[pos:]!r}; a path is "
                             f"names joined by dots with optional [index] or [joint name], "
                             f"e.g. 'pose.position.z' or 'position[hip]'")
        if mt.group(1):
            steps.append(("attr", mt.group(1)))
        else:
            key = mt.group(2).strip()
            steps.append(("index", int(key)) if re.fullmatch(r"-?\d+", key) else ("name", key))
        pos = mt.end()
    if not steps or steps[0][0] != "attr":
        raise ValueError(f"field {path_text!r}: empty or starting with an index; give a path "
                         f"such as 'data' or 'position[hip]'")
    return msgtype, steps


def _same_type(given: str, actual: str) -> bool:
    g, a = given.split("/"), actual.split("/")
    return (g[0], g[-1]) == (a[0], a[-1])


def _fields(msg) -> list[str]:
    return [f.name for f in dataclasses.fields(msg) if not f.name.startswith("__")]


def _is_number(v) -> bool:
    return isinstance(v, (bool, int, float, np.integer, np.floating, np.bool_))


def _numeric_paths(msg, prefix: str = "", depth: int = 0) -> list[str]:
    """Paths of the numeric fields of ``msg`` (arrays of numbers as ``name[...]``)."""
    out: list[str] = []
    for name in _fields(msg):
        v = getattr(msg, name)
        p = f"{prefix}{name}"
        if _is_number(v):
            out.append(p)
        elif isinstance(v, np.ndarray) and v.dtype.kind in "biuf":
            out.append(f"{p}[...]")
        elif dataclasses.is_dataclass(v) and depth < 6:
            out += _numeric_paths(v, p + ".", depth + 1)
    return out


def _type_name(v) -> str:
    return getattr(v, "__msgtype__", None) or type(v).__name__


def _extract(msg, steps, field_text: str) -> float:
    """The number at ``steps`` in ``msg``; ``_FieldProblem`` saying what is wrong."""
    v = msg
    where = ""
    for kind, key in steps:
        if kind == "attr":
            v = _field_step(msg, v, key, where)
            where = f"{where}.{key}" if where else key
            continue
        if not isinstance(v, (np.ndarray, list, tuple)):
            raise _FieldProblem(f"{where} ({_type_name(v)}) is not an array: drop [{key}]")
        idx = _index_of(msg, steps, where, kind, key)
        if not -len(v) <= idx < len(v):
            raise _FieldProblem(f"{where}[{key}]: index {idx} out of range, {where} holds "
                                f"{len(v)} value(s)")
        v = v[idx]
        where = f"{where}[{key}]"
    return _as_number(msg, v, where)


def _field_step(msg, v, key: str, where: str):
    """Field ``key`` of ``v`` (the part ``where`` of ``msg``)."""
    if not dataclasses.is_dataclass(v):
        raise _FieldProblem(f"{where} is a {type(v).__name__}, it has no fields: drop "
                            f"'.{key}' (numeric fields of {_type_name(msg)}: "
                            f"{', '.join(_numeric_paths(msg))})")
    if key not in _fields(v):
        fields = [where + "." + p for p in _numeric_paths(v)] if where else _numeric_paths(msg)
        raise _FieldProblem(
            f"no field {key!r}" + (f" in {where} ({_type_name(v)})" if where else "")
            + f" of {_type_name(msg)}; its numeric fields: " + (", ".join(fields) or "none"))
    return getattr(v, key)


def _index_of(msg, steps, where: str, kind: str, key) -> int:
    """The index of ``[key]`` in the array ``where``: ``key`` itself, or for a joint name its
    place in the message's ``name`` array."""
    if kind != "name":
        return key
    parent = _parent(msg, steps, where)
    names = list(getattr(parent, "name", None) or []) if parent is not None else []
    if not names:
        raise _FieldProblem(f"{where}[{key}]: the message has no 'name' array to look "
                            f"{key!r} up in; give an index, e.g. {where}[0]")
    if key not in names:
        raise _FieldProblem(f"no joint {key!r} in {where}; the message's names: "
                            + ", ".join(map(str, names)))
    return names.index(key)


def _as_number(msg, v, where: str) -> float:
    """``v`` (the value at ``where`` in ``msg``) as a float, or what it is instead."""
    if isinstance(v, np.ndarray) and v.dtype.kind in "biuf":
        raise _FieldProblem(f"{where} is an array of {v.size} number(s): pick one, e.g. "
                            f"{where}[0]" + (f" or {where}[{msg.name[0]}]"
                                             if _fields(msg).count("name") and len(msg.name) else ""))
    if not _is_number(v):
        if dataclasses.is_dataclass(v):
            raise _FieldProblem(f"{where} is a {_type_name(v)} message, not a number; its numeric "
                                f"fields: " + ", ".join(f"{where}.{p}" for p in _numeric_paths(v)))
        raise _FieldProblem(f"{where} is a {type(v).__name__} ({v!r:.40}), not a number")
    return float(v)


def _parent(msg, steps, where):
    """The message holding the array at ``where`` (for its ``name`` list)."""
    v = msg
    for kind, key in steps:
        if kind != "attr":
            break
        if getattr(v, key, None) is None:
            return None
        if not dataclasses.is_dataclass(getattr(v, key)):
            return v
        v = getattr(v, key)
    return v


class _FieldProblem(SlipcasError):
    """What is wrong with a field path in one message (turned into the log's error)."""


# ------------------------------------------------------------------ reading
def _rosbags(path, error):
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise error(path, None, "reading ROS bags needs the optional dependency rosbags: "
                    "pip install 'slipcas[ros]'") from None
    return AnyReader, Stores, get_typestore


def _bad_bag(path, exc, error):
    text = " ".join(str(a) for a in exc.args) if exc.args else type(exc).__name__
    text = text.strip("()',")
    if "not indexed" in text:
        hint = ("the recorder stopped before closing it; run 'rosbag reindex' on a copy, "
                "then read the copy")
    elif "index looks damaged" in text or "magic" in text or "Truncated" in text or "malformed" in text:
        hint = "the file is truncated or damaged (was the recording cut off?)"
    else:
        hint = "not a readable ROS bag"
    return error(path, None, f"cannot read the ROS bag: {text}: {hint}")


def _topic_list(topics) -> str:
    return "; ".join(f"{name} ({info.msgtype}, {info.msgcount} messages)"
                     for name, info in sorted(topics.items())) or "none"


def read_bag_series(
    path: PathLike,
    wanted: Mapping[str, tuple[str, str]],
    stamp: str | None = None,
    error: type = None,
) -> tuple[dict[str, tuple[np.ndarray, np.ndarray]], dict]:
    """Read fields of topics of a bag: ``{key: (stamps_ns, values)}`` and facts about it.

    Parameters
    ----------
    path : str or pathlib.Path
        The bag (see the module text).
    wanted : mapping
        ``{key: (topic, field path)}``.
    stamp : {"header", "receive"}, optional
        Where the times come from (default: the header when the type has one).
    error : type
        Error class raised (default :class:`~slipcas.identification.HopLogError`).

    Returns
    -------
    series : dict
        ``{key: (int64 stamps in ns, float values)}`` in the order of the messages.
    info : dict
        ``format``, ``stamp`` (per topic) and ``types`` (per topic).
    """
    from .log_io import HopLogError

    error = error or HopLogError
    p = Path(path)
    _check_bag_path(p, stamp, error)
    AnyReader, Stores, get_typestore = _rosbags(p, error)
    parsed = {}
    for key, (topic, field) in wanted.items():
        try:
            parsed[key] = parse_field(field)
        except ValueError as exc:
            raise error(p, None, str(exc)) from None
    try:
        reader = AnyReader([p], default_typestore=get_typestore(Stores.LATEST))
        reader.open()
    except Exception as exc:  # every rosbags failure to open is a bad bag
        raise _bad_bag(p, exc, error) from None
    try:
        topics = reader.topics
        conns = []
        for key, (topic, field) in wanted.items():
            info = _checked_topic(reader, topics, topic, field, parsed[key][0], p, error)
            conns += [c for c in info.connections if c not in conns]
        by_topic: dict[str, list[str]] = {}
        for key, (topic, _) in wanted.items():
            by_topic.setdefault(topic, []).append(key)
        try:
            stamps, values, use = _read_messages(reader, conns, by_topic, wanted, parsed, stamp, p, error)
        except Exception as exc:
            if isinstance(exc, error) or type(exc).__module__.startswith("slipcas"):
                raise
            raise _bad_bag(p, exc, error) from None
    finally:
        reader.close()
    _check_stamps(stamps, use, p, error)
    series = {k: (np.asarray(stamps[wanted[k][0]], dtype=np.int64), np.asarray(v, dtype=float))
              for k, v in values.items()}
    info = {"format": _bag_kind(p), "stamp": use,
            "types": {t: topics[t].msgtype for t in by_topic}}
    return series, info


def _check_bag_path(p: Path, stamp: str | None, error) -> None:
    """``error`` for a bad ``stamp`` or a path that cannot be a bag."""
    if stamp is not None and stamp not in STAMPS:
        raise error(p, None, f"stamp={stamp!r}: use 'header' or 'receive' (CLI --stamp)")
    if not p.exists():
        raise error(p, None, "no such file or folder")
    if p.is_dir() and not (p / "metadata.yaml").is_file():
        raise error(p, None, "a folder without metadata.yaml is not a ROS 2 bag (give the bag "
                    "folder, or its .db3/.mcap file)")


def _checked_topic(reader, topics, topic: str | None, field: str, want_type: str | None, p: Path, error):
    """The bag's info on ``topic``: there, one known message type (``want_type`` when the
    field names one), some messages; ``error`` listing what the bag holds otherwise."""
    if topic is None:
        raise error(p, None, f"no topic given for {field!r} (topic=, CLI --topic); the "
                    f"bag's topics: {_topic_list(topics)}")
    if topic not in topics:
        raise error(p, None, f"no topic {topic!r} in the bag (topic=, CLI --topic); its "
                    f"topics: {_topic_list(topics)}")
    info = topics[topic]
    if info.msgtype is None:
        raise error(p, None, f"topic {topic!r} carries several message types; record one "
                    f"type per topic")
    if info.msgcount == 0:
        raise error(p, None, f"topic {topic!r} ({info.msgtype}) has no messages")
    try:
        reader.typestore.get_msgdef(info.msgtype)
    except Exception:
        raise error(p, None, f"unknown message type {info.msgtype!r} on topic {topic!r}: "
                    f"the bag carries no definition of it and it is not a standard ROS "
                    f"type") from None
    if want_type is not None and not _same_type(want_type, info.msgtype):
        raise error(p, None, f"field {field!r}: topic {topic!r} carries {info.msgtype}, "
                    f"not {want_type}")
    return info


def _read_messages(reader, conns, by_topic: dict, wanted, parsed, stamp: str | None, p: Path, error):
    """``(stamps per topic (ns), values per key, stamp source per topic)`` of every message
    on ``conns``, in order."""
    stamps: dict[str, list[int]] = {t: [] for t in by_topic}
    values: dict[str, list[float]] = {k: [] for k in wanted}
    use: dict[str, str] = {}
    count: dict[str, int] = {t: 0 for t in by_topic}
    for con, t_recv, raw in reader.messages(connections=conns):
        if con.topic not in by_topic:
            continue
        try:
            msg = reader.deserialize(raw, con.msgtype)
        except Exception as exc:
            raise error(p, None, f"cannot decode a {con.msgtype} message on {con.topic!r} "
                        f"(message {count[con.topic] + 1}): {exc}") from None
        count[con.topic] += 1
        n = count[con.topic]
        if con.topic not in use:
            use[con.topic] = _stamp_source(msg, con, stamp, p, error)
        if use[con.topic] == "header":
            st = msg.header.stamp
            stamps[con.topic].append(int(st.sec) * 1_000_000_000 + int(st.nanosec))
        else:
            stamps[con.topic].append(int(t_recv))
        for key in by_topic[con.topic]:
            try:
                values[key].append(_extract(msg, parsed[key][1], wanted[key][1]))
            except _FieldProblem as exc:
                raise error(p, n, f"topic {con.topic!r}, field {wanted[key][1]!r}: {exc}",
                            "sample") from None
    return stamps, values, use


def _stamp_source(msg, con, stamp: str | None, p: Path, error) -> str:
    """``"header"`` or ``"receive"`` for the topic of ``msg``: ``stamp`` when given (a
    header asked for must be there), else the header when the message has one."""
    has_header = "header" in _fields(msg) and hasattr(msg.header, "stamp")
    if stamp == "header" and not has_header:
        raise error(p, None, f"topic {con.topic!r} ({con.msgtype}) has no header "
                    f"stamp: use the receive time (stamp='receive', CLI --stamp "
                    f"receive)")
    return stamp or ("header" if has_header else "receive")


def _check_stamps(stamps: dict, use: dict, p: Path, error) -> None:
    """``error`` for a topic without messages or whose header stamps are all the same."""
    for topic, st in stamps.items():
        if not st:
            raise error(p, None, f"topic {topic!r} has no messages")
        if use[topic] == "header" and len(st) > 1 and len(set(st)) == 1:
            raise error(p, None, f"the header stamps of topic {topic!r} are all {st[0]} ns (the "
                        f"publisher does not set them): use the receive time (stamp='receive', "
                        f"CLI --stamp receive)")


# ------------------------------------------------------------------ hop logs
def _refuse_csv_options(path, error, **given):
    for name, value in given.items():
        if value is not None:
            flag = "--" + name.replace("_column", "_col").replace("_", "-")
            raise error(path, None, f"{name}={value!r} (CLI {flag}) applies to CSV logs; in a ROS "
                        f"bag the times are the message stamps (stamp=, CLI --stamp header|receive) "
                        f"and the values are named by field= (CLI --field)")


def read_bag_hop_log(
    path: PathLike,
    topic: str | None = None,
    field: str | None = None,
    *,
    stamp: str | None = None,
    height_unit: str | None = None,
    counts_per_m: float | None = None,
    height_offset: float = 0.0,
    time_unit: str | None = None,
    time_column: str | None = None,
    height_column: str | None = None,
):
    """A vertical-hop log from one numeric field of one topic of a bag.

    Parameters
    ----------
    path : str or pathlib.Path
        The bag (``.bag``, ``.db3``, ``.mcap`` or a ROS 2 bag folder).
    topic : str
        The height topic, e.g. ``"/rig/height"``.
    field : str
        Path of the height in the message (see the module text), e.g. ``"data"``,
        ``"pose.position.z"`` or ``"position[boom]"``.
    stamp : {"header", "receive"}, optional
        Sample times from the header stamp or the receive time (default: the header when
        the type has one).
    height_unit : {"m", "mm", "counts"}, optional
        Unit of the field (default m); ``counts`` need ``counts_per_m``.
    counts_per_m : float, optional
        Encoder counts per metre of height.
    height_offset : float
        Added to every converted height, m.
    time_unit, time_column, height_column
        CSV options: refused for a bag (the error says what to give instead).

    Returns
    -------
    HopLog
        Times in s from the first sample; ``meta`` holds ``format``, ``topic``, ``field``,
        ``stamp``, ``msgtype`` and ``t0_ns``.

    Raises
    ------
    HopLogError
        See the module text.
    """
    from .log_io import HopLog, HopLogError

    p = Path(path)
    _refuse_csv_options(p, HopLogError, time_unit=time_unit, time_column=time_column,
                        height_column=height_column)
    if field is None or topic is None:
        what = "field" if topic is not None else "topic and field"
        flags = "--field" if topic is not None else "--topic, --field"
        raise HopLogError(p, None, f"give the height {what} (CLI {flags}), e.g. --topic /rig/height "
                          f"--field data" + _fields_hint(p, topic, HopLogError))
    series, info = read_bag_series(p, {"z": (topic, field)}, stamp, HopLogError)
    t_ns, z = series["z"]
    t = (t_ns - t_ns[0]).astype(float) * 1e-9
    log = HopLog.from_arrays(t, z, name=str(p), height_unit=height_unit or "m",
                             counts_per_m=counts_per_m, height_offset=height_offset)
    log.meta.update(format=info["format"], topic=topic, field=field, stamp=info["stamp"][topic],
                    msgtype=info["types"][topic], t0_ns=int(t_ns[0]))
    return log


def _fields_hint(p, topic, error) -> str:
    """``"; topic X (type) has fields a, b"`` (or the topic list), for a missing field."""
    try:
        read_bag_series(p, {"_": (topic, "__none__")}, "receive", error)
    except error as exc:
        msg = str(exc)
        for key in ("numeric fields:", "topics:"):
            if key in msg:
                whose = "the bag's" if key == "topics:" else f"{topic}'s"
                return f"; {whose} {key} " + msg.split(key, 1)[1].strip()
        raise
    return ""


# ------------------------------------------------------------------ running logs
_RUN_QUANTITIES = ("y", "z", "theta", "tau", "rho", "contact")
_RUN_REQUIRED = ("y", "z", "theta")


def split_spec(spec: str, topic: str | None) -> tuple[str | None, str]:
    """``"/topic:path"`` -> ``("/topic", "path")``; ``"path"`` -> ``(topic, "path")``."""
    spec = str(spec).strip()
    if spec.startswith("/") and ":" in spec:
        tp, _, field = spec.partition(":")
        return tp, field
    return topic, spec


def read_bag_run_log(
    path: PathLike,
    topic: str | None = None,
    field: Mapping[str, str] | None = None,
    *,
    stamp: str | None = None,
    length_unit: str | None = None,
    angle_unit: str | None = None,
    torque_unit: str | None = None,
    time_unit: str | None = None,
    **csv_options,
):
    """A planar running log from fields of one or several topics of a bag.

    Parameters
    ----------
    path : str or pathlib.Path
        The bag.
    topic : str, optional
        Default topic of the fields that do not name theirs.
    field : mapping
        ``{quantity: spec}`` for the quantities ``y``, ``z``, ``theta`` (required) and
        ``tau``, ``rho``, ``contact`` (optional); ``spec`` is ``"PATH"`` (on ``topic``) or
        ``"/topic:PATH"``, e.g. ``{"y": "pose.position.y", "z": "pose.position.z",
        "theta": "/rig/joints:position[hip]", "tau": "/rig/joints:effort[hip]"}``.
    stamp : {"header", "receive"}, optional
        As :func:`read_bag_hop_log` (the same rule for every topic).
    length_unit, angle_unit, torque_unit : str, optional
        Units of the fields, as for CSV logs (default SI: m, rad, N m).
    time_unit, **csv_options
        CSV options (``*_column``): refused for a bag.

    Returns
    -------
    RunLog
        On the stamps of the ``z`` topic (the module text gives the alignment rule);
        ``meta`` holds ``format``, ``fields`` (quantity -> ``/topic:path``), ``stamp``,
        ``t0_ns`` and ``dropped``.

    Raises
    ------
    RunLogError
        See the module text; also a quantity not in y, z, theta, tau, rho, contact, a
        required one missing, or a gap in an interpolated topic.
    """
    from .running.log_io import MIN_RUN_SAMPLES, RunLog, RunLogError

    p = Path(path)
    _refuse_csv_options(p, RunLogError, time_unit=time_unit,
                        **{k: v for k, v in csv_options.items() if k.endswith("_column")})
    unknown = sorted(k for k in csv_options if not k.endswith("_column"))
    if unknown:
        raise TypeError(f"unknown read option(s) {unknown}")
    field = dict(field or {})
    bad = sorted(set(field) - set(_RUN_QUANTITIES))
    if bad:
        raise RunLogError(p, None, f"field for {bad}: the quantities of a running log are "
                          f"{', '.join(_RUN_QUANTITIES)} (CLI --field Q=PATH)")
    missing = [q for q in _RUN_REQUIRED if q not in field]
    if missing:
        raise RunLogError(p, None, f"no field for {', '.join(missing)}: a running log needs y, z "
                          f"and theta (field={{'z': 'pose.position.z', ...}}, CLI --field "
                          f"z=pose.position.z; '/topic:PATH' for another topic than --topic)")
    wanted = {q: split_spec(s, topic) for q, s in field.items()}
    series, info = read_bag_series(p, wanted, stamp, RunLogError)
    ref_topic = wanted["z"][0]
    t_ref = series["z"][0]
    t0 = int(t_ref[0])
    # window where every topic has data: no extrapolation
    lo, hi = t_ref[0], t_ref[-1]
    for q, (ts, _) in series.items():
        lo, hi = max(lo, ts[0]), min(hi, ts[-1])
    keep = (t_ref >= lo) & (t_ref <= hi)
    kept = int(keep.sum())
    if kept < MIN_RUN_SAMPLES:
        spans = ", ".join(f"{tp} {(series[qs[0]][0][0] - t0) * 1e-9:.6g}..{(series[qs[0]][0][-1] - t0) * 1e-9:.6g} s"
                          for tp, qs in _group(wanted).items())
        raise RunLogError(p, None, f"the topics overlap in time for only {kept} height sample(s) "
                          f"(a running log needs {MIN_RUN_SAMPLES}); spans from the first height "
                          f"sample: {spans}")
    tk = t_ref[keep]
    cols = {}
    for q, (ts, vals) in series.items():
        if wanted[q][0] == ref_topic:
            cols[q] = vals[keep]
            continue
        cols[q] = _align(p, wanted[q][0], ts, vals, tk, t0, hold=(q == "contact"), error=RunLogError)
    t = (tk - tk[0]).astype(float) * 1e-9
    log = RunLog.from_arrays(t, cols["y"], cols["z"], cols["theta"], tau=cols.get("tau"),
                             rho=cols.get("rho"), contact=cols.get("contact"), name=str(p),
                             length_unit=length_unit or "m", angle_unit=angle_unit or "rad",
                             torque_unit=torque_unit or "N m")
    log.meta.update(format=info["format"], fields={q: f"{tp}:{f}" for q, (tp, f) in wanted.items()},
                    stamp=info["stamp"], t0_ns=int(tk[0]), dropped=int(keep.size - kept),
                    reference_topic=ref_topic)
    return log


def _group(wanted):
    out: dict[str, list[str]] = {}
    for q, (tp, _) in wanted.items():
        out.setdefault(tp, []).append(q)
    return out


def _align(path, topic, ts, vals, tk, t0, hold, error):
    """``vals`` (stamps ``ts``) at the stamps ``tk``: linear, or last value (``hold``);
    an error for a gap longer than MAX_GAP_PERIODS median periods around a stamp."""
    if ts.size > 1 and np.any(np.diff(ts) <= 0):
        j = int(np.flatnonzero(np.diff(ts) <= 0)[0]) + 1
        raise error(path, j + 1, f"topic {topic!r}: time not increasing ({ts[j]} ns after "
                    f"{ts[j - 1]} ns); cannot align it", "sample")
    x = (ts - t0).astype(float)
    xq = (tk - t0).astype(float)
    if ts.size > 1:
        dt = np.diff(x)
        limit = MAX_GAP_PERIODS * float(np.median(dt))
        j = np.clip(np.searchsorted(x, xq, side="right") - 1, 0, ts.size - 2)
        gaps = dt[j] > limit
        if np.any(gaps):
            i = int(np.flatnonzero(gaps)[0])
            raise error(path, None, f"topic {topic!r} has a gap of {dt[j[i]] * 1e-9:.6g} s at "
                        f"{x[j[i]] * 1e-9:.6g} s (more than {MAX_GAP_PERIODS:g} of its median "
                        f"periods, {np.median(dt) * 1e-9:.6g} s): cannot interpolate across it")
    if hold:
        j = np.clip(np.searchsorted(x, xq, side="right") - 1, 0, ts.size - 1)
        return vals[j]
    return np.interp(xq, x, vals)

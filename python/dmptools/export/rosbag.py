"""A robot trajectory as a ROS 2 bag (MCAP) that a robot stack can play and any MCAP reader can
open, without a ROS install (the ``mcap`` and ``mcap-ros2-support`` packages: ``pip install
"dmptools[robot]"``).

The bag holds one ``trajectory_msgs/msg/MultiDOFJointTrajectory`` on ``/dmptools/trajectory``,
the standard message for a Cartesian trajectory with velocities and accelerations: one "joint",
the pen, whose points carry its position on the sheet (``transforms``, z = 0, identity rotation),
its velocity and acceleration (``velocities`` / ``accelerations``, linear part) and
``time_from_start``, in the frame ``header.frame_id`` (``sheet``, see dmptools.export.sheet).
"""

from __future__ import annotations

import io
import os

import numpy as np

from dmptools.export.sheet import RobotTrajectory
from dmptools.fileio import atomic_file

TOPIC = "/dmptools/trajectory"
FRAME_ID = "sheet"
JOINT = "pen"
DATATYPE = "trajectory_msgs/msg/MultiDOFJointTrajectory"
_SEP = "=" * 80
# The message definitions of ROS 2 (rolling), the main type first, then each type it uses
MSGDEF = "\n".join([
    "std_msgs/Header header", "string[] joint_names", "MultiDOFJointTrajectoryPoint[] points",
    _SEP, "MSG: trajectory_msgs/MultiDOFJointTrajectoryPoint",
    "geometry_msgs/Transform[] transforms", "geometry_msgs/Twist[] velocities",
    "geometry_msgs/Twist[] accelerations", "builtin_interfaces/Duration time_from_start",
    _SEP, "MSG: std_msgs/Header", "builtin_interfaces/Time stamp", "string frame_id",
    _SEP, "MSG: builtin_interfaces/Time", "int32 sec", "uint32 nanosec",
    _SEP, "MSG: builtin_interfaces/Duration", "int32 sec", "uint32 nanosec",
    _SEP, "MSG: geometry_msgs/Transform", "Vector3 translation", "Quaternion rotation",
    _SEP, "MSG: geometry_msgs/Twist", "Vector3 linear", "Vector3 angular",
    _SEP, "MSG: geometry_msgs/Vector3", "float64 x", "float64 y", "float64 z",
    _SEP, "MSG: geometry_msgs/Quaternion", "float64 x 0", "float64 y 0", "float64 z 0", "float64 w 1",
]) + "\n"


class BagError(ValueError):
    """An MCAP file that is not a dmptools trajectory bag, or the packages to write one missing."""


def _mcap():
    try:
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory
        from mcap_ros2.writer import Writer
    except ImportError as e:
        raise BagError("writing or reading a ROS 2 bag needs the packages mcap and mcap-ros2-support: "
                       'pip install "dmptools[robot]"') from e
    return Writer, make_reader, DecoderFactory


def _time(ns: int) -> dict:
    """builtin_interfaces Time / Duration of a whole number of nanoseconds."""
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def _vec(v) -> dict:
    return {"x": float(v[0]), "y": float(v[1]), "z": 0.0}


def write_bag(path: str | os.PathLike, traj: RobotTrajectory, stamp_ns: int = 0) -> None:
    """``traj`` (in metres on the sheet) as one MultiDOFJointTrajectory message, written
    atomically; ``stamp_ns``: the header's stamp and the message's log time (0: a bag whose bytes
    depend on the trajectory alone)."""
    if traj.unit != "m":
        raise BagError("a ROS 2 bag holds metres: give the sheet (--paper) too")
    Writer, _, _ = _mcap()
    zero = {"x": 0.0, "y": 0.0, "z": 0.0}
    points = [{"transforms": [{"translation": _vec(p), "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}],
               "velocities": [{"linear": _vec(v), "angular": zero}],
               "accelerations": [{"linear": _vec(a), "angular": zero}],
               "time_from_start": _time(int(round(t * 1e9)))}
              for t, p, v, a in zip(traj.t, traj.position, traj.velocity, traj.acceleration)]
    msg = {"header": {"stamp": _time(int(stamp_ns)), "frame_id": FRAME_ID}, "joint_names": [JOINT],
           "points": points}
    buf = io.BytesIO()
    writer = Writer(buf)
    writer.write_message(TOPIC, writer.register_msgdef(DATATYPE, MSGDEF), msg, log_time=stamp_ns,
                         publish_time=stamp_ns)
    writer.finish()
    with atomic_file(path) as f:
        f.write(buf.getvalue())


def read_bag(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """The trajectory of a bag :func:`write_bag` wrote: t (n,), position, velocity and
    acceleration (n, 3), metres in the ``frame_id`` frame."""
    _, make_reader, DecoderFactory = _mcap()
    with open(path, "rb") as f:
        try:
            decoded = list(make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(topics=[TOPIC]))
        except Exception as e:  # the mcap packages raise errors of their own for damaged files
            raise BagError(f"{path} is not a readable MCAP file: {type(e).__name__}: {e}") from e
    if len(decoded) != 1 or decoded[0][0].name != DATATYPE:
        raise BagError(f"{path} holds no single {DATATYPE} on {TOPIC}: not a trajectory of dmptools")
    msg = decoded[0][3]
    pts = msg.points
    vec = lambda v: (v.x, v.y, v.z)
    return {"frame_id": msg.header.frame_id, "joint_names": list(msg.joint_names),
            "t": np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in pts]),
            "position": np.array([vec(p.transforms[0].translation) for p in pts]),
            "velocity": np.array([vec(p.velocities[0].linear) for p in pts]),
            "acceleration": np.array([vec(p.accelerations[0].linear) for p in pts])}

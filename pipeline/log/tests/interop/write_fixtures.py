#!/usr/bin/env python3
"""Writes the MCAP fixtures under ../data with the official Python writers.

    pip install mcap mcap-ros1-support mcap-ros2-support
    python3 write_fixtures.py            # from this directory

Produces ros2_python.mcap (mcap-ros2-support, cdr, zstd chunks) and
ros1_python.mcap (mcap-ros1-support, ros1, lz4 chunks). Each holds three
messages on each of /lidar/points (sensor_msgs/PointCloud2), /cam0/image/compressed
(sensor_msgs/CompressedImage) and /leica/position (geometry_msgs/PointStamped).
tests/interop.rs decodes them with uavcast-log and checks every value below;
the formulas here and there must agree.

The message definitions are the standard ROS ones, written out here so that
the files do not depend on uavcast-log's own schema texts.
"""

import math
import os
import struct
from io import BytesIO

from mcap.writer import CompressionType
from mcap_ros1._vendor.genpy import dynamic
from mcap_ros1.writer import Writer as Ros1Writer
from mcap_ros2.writer import Writer as Ros2Writer

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "data")
SEP = "=" * 80 + "\n"

ROS1_HEADER = SEP + """MSG: std_msgs/Header
# Standard metadata for higher-level stamped data types.
# This is generally used to communicate timestamped data
# in a particular coordinate frame.
#
# sequence ID: consecutively increasing ID
uint32 seq
#Two-integer timestamp that is expressed as:
# * stamp.sec: seconds (stamp_secs) since epoch (in Python the variable is called 'secs')
# * stamp.nsec: nanoseconds since stamp_secs (in Python the variable is called 'nsecs')
# time-handling sugar is provided by the client library
time stamp
#Frame this data is associated with
string frame_id
"""

ROS2_HEADER = SEP + """MSG: std_msgs/Header
# Standard metadata for higher-level stamped data types.
builtin_interfaces/Time stamp
string frame_id
""" + SEP + """MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""

POINT_FIELD = SEP + """MSG: sensor_msgs/PointField
uint8 INT8    = 1
uint8 UINT8   = 2
uint8 INT16   = 3
uint8 UINT16  = 4
uint8 INT32   = 5
uint8 UINT32  = 6
uint8 FLOAT32 = 7
uint8 FLOAT64 = 8
string name
uint32 offset
uint8  datatype
uint32 count
"""

CLOUD_BODY = """uint32 height
uint32 width
PointField[] fields
bool    is_bigendian
uint32  point_step
uint32  row_step
uint8[] data
bool is_dense
"""

GEOMETRY_POINT = SEP + """MSG: geometry_msgs/Point
float64 x
float64 y
float64 z
"""

DEFS = {
    "ros1": {
        "sensor_msgs/PointCloud2": "Header header\n" + CLOUD_BODY + ROS1_HEADER + POINT_FIELD,
        "sensor_msgs/CompressedImage": "Header header\nstring format\nuint8[] data\n" + ROS1_HEADER,
        "geometry_msgs/PointStamped": "Header header\nPoint point\n" + ROS1_HEADER + GEOMETRY_POINT,
    },
    "ros2": {
        "sensor_msgs/msg/PointCloud2": "std_msgs/Header header\n" + CLOUD_BODY + ROS2_HEADER + POINT_FIELD,
        "sensor_msgs/msg/CompressedImage": "std_msgs/Header header\nstring format\nuint8[] data\n" + ROS2_HEADER,
        "geometry_msgs/msg/PointStamped": "std_msgs/Header header\nPoint point\n" + ROS2_HEADER + GEOMETRY_POINT,
    },
}

T0 = 1_700_000_000
LOG0_NS = T0 * 1_000_000_000
POINTS = 8
# x, y, z, intensity float32 at 0, 4, 8, 16; ring uint16 at 20; t uint32 at 24.
FIELDS = [("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("intensity", 16, 7), ("ring", 20, 4), ("t", 24, 6)]
POINT_STEP = 32


def cloud_data(i):
    """Point k of message i; point 3 has x = NaN (readers skip it)."""
    out = bytearray()
    for k in range(POINTS):
        x = math.nan if k == 3 else i + 0.5 * k
        p = bytearray(POINT_STEP)
        struct.pack_into("<fff", p, 0, x, -float(k), 0.25 * k)
        struct.pack_into("<f", p, 16, 10.0 * k)
        struct.pack_into("<H", p, 20, k % 4)
        struct.pack_into("<I", p, 24, 1000 * k)
        out += p
    return bytes(out)


def messages(i):
    """(topic, log_time, fields) for message i of each topic, as plain dicts."""
    cloud = {
        "stamp": (T0 + i, 500_000_000),
        "frame_id": "lidar",
        "height": 1,
        "width": POINTS,
        "fields": [{"name": n, "offset": o, "datatype": d, "count": 1} for n, o, d in FIELDS],
        "is_bigendian": False,
        "point_step": POINT_STEP,
        "row_step": POINT_STEP * POINTS,
        "data": cloud_data(i),
        "is_dense": False,
    }
    image = {"stamp": (T0 + i, 0), "frame_id": "cam0", "format": "jpeg", "data": bytes(range(i, i + 20))}
    point = {"stamp": (T0 + i, 250_000_000 + i), "frame_id": "leica", "x": 1.5 * i, "y": -2.0, "z": 3.25 + i}
    base = LOG0_NS + i * 100_000_000
    return [
        ("/lidar/points", base, "PointCloud2", cloud),
        ("/cam0/image/compressed", base + 1, "CompressedImage", image),
        ("/leica/position", base + 2, "PointStamped", point),
    ]


def ros2_dict(kind, m):
    header = {"stamp": {"sec": m["stamp"][0], "nanosec": m["stamp"][1]}, "frame_id": m["frame_id"]}
    if kind == "PointStamped":
        return {"header": header, "point": {"x": m["x"], "y": m["y"], "z": m["z"]}}
    body = {k: v for k, v in m.items() if k not in ("stamp", "frame_id")}
    return {"header": header, **body}


def write_ros2(path):
    with open(path, "wb") as f:
        writer = Ros2Writer(f, compression=CompressionType.ZSTD)
        schemas = {name.split("/")[-1]: writer.register_msgdef(name, text) for name, text in DEFS["ros2"].items()}
        for i in range(3):
            for topic, log_time, kind, m in messages(i):
                writer.write_message(topic, schemas[kind], ros2_dict(kind, m), log_time=log_time, publish_time=log_time)
        writer.finish()


def write_ros1(path):
    types = {}
    for name, text in DEFS["ros1"].items():
        types[name.split("/")[-1]] = dynamic.generate_dynamic(name, text)[name]
    field_type = dynamic.generate_dynamic("sensor_msgs/PointCloud2", DEFS["ros1"]["sensor_msgs/PointCloud2"])[
        "sensor_msgs/PointField"
    ]
    with open(path, "wb") as f:
        writer = Ros1Writer(f, compression=CompressionType.LZ4)
        for i in range(3):
            for topic, log_time, kind, m in messages(i):
                msg = types[kind]()
                msg.header.seq = i
                msg.header.stamp.secs, msg.header.stamp.nsecs = m["stamp"]
                msg.header.frame_id = m["frame_id"]
                if kind == "PointStamped":
                    msg.point.x, msg.point.y, msg.point.z = m["x"], m["y"], m["z"]
                elif kind == "CompressedImage":
                    msg.format, msg.data = m["format"], m["data"]
                else:
                    for key in ("height", "width", "is_bigendian", "point_step", "row_step", "data", "is_dense"):
                        setattr(msg, key, m[key])
                    msg.fields = [field_type(**fd) for fd in m["fields"]]
                writer.write_message(topic, msg, log_time=log_time, publish_time=log_time, sequence=i)
        writer.finish()


if __name__ == "__main__":
    os.makedirs(DATA, exist_ok=True)
    write_ros2(os.path.join(DATA, "ros2_python.mcap"))
    write_ros1(os.path.join(DATA, "ros1_python.mcap"))
    for name in ("ros2_python.mcap", "ros1_python.mcap"):
        print(name, os.path.getsize(os.path.join(DATA, name)), "bytes")

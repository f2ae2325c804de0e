#!/usr/bin/env python3
"""Decodes an MCAP file with the official Python readers and prints JSON.

    pip install mcap mcap-ros1-support mcap-ros2-support
    python3 read_with_official.py FILE.mcap

Output: {"profile": ..., "channels": [{"topic", "schema", "schema_encoding",
"message_encoding", "count"}], "messages": [{"topic", "log_time", "schema",
"stamp_ns", "frame_id", ...type-specific fields}]}. tests/interop.rs runs it on
files written by uavcast-log and compares with what it wrote. Exits non-zero
(with the reason on stderr) if any message fails to decode.
"""

import json
import struct
import sys

from mcap.reader import make_reader
from mcap_ros1.decoder import DecoderFactory as Ros1DecoderFactory
from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory

STRUCT = {1: "b", 2: "B", 3: "h", 4: "H", 5: "i", 6: "I", 7: "f", 8: "d"}


def stamp_ns(header):
    stamp = header.stamp
    if hasattr(stamp, "nanosec"):  # ROS2 builtin_interfaces/Time
        return stamp.sec * 1_000_000_000 + stamp.nanosec
    return stamp.secs * 1_000_000_000 + stamp.nsecs  # ROS1 time


def get(msg, *names):
    """A field by its ROS2 (lower case) or ROS1 (upper case) name."""
    for name in names:
        if hasattr(msg, name):
            return getattr(msg, name)
    raise AttributeError(names)


def points(cloud):
    """Every point of a PointCloud2 as {field: value}, parsed with struct."""
    order = ">" if cloud.is_bigendian else "<"
    data = bytes(cloud.data)
    out = []
    for row in range(cloud.height):
        for col in range(cloud.width):
            base = row * cloud.row_step + col * cloud.point_step
            out.append(
                {f.name: struct.unpack_from(order + STRUCT[f.datatype], data, base + f.offset)[0] for f in cloud.fields}
            )
    return out


def summarize(schema_name, msg):
    kind = schema_name.split("/")[-1]
    out = {"stamp_ns": stamp_ns(msg.header), "frame_id": msg.header.frame_id}
    if kind == "PointCloud2":
        out["fields"] = [[f.name, f.offset, f.datatype, f.count] for f in msg.fields]
        out["point_step"] = msg.point_step
        out["points"] = points(msg)
    elif kind == "CustomMsg":
        out["timebase"] = msg.timebase
        out["point_num"] = msg.point_num
        out["lidar_id"] = msg.lidar_id
        out["points"] = [
            [p.offset_time, p.x, p.y, p.z, p.reflectivity, p.tag, p.line] for p in msg.points
        ]
    elif kind == "CompressedImage":
        out["format"] = msg.format
        out["data"] = list(bytes(msg.data))
    elif kind == "Image":
        out["size"] = [msg.width, msg.height, msg.step]
        out["encoding"] = msg.encoding
        out["data"] = list(bytes(msg.data))
    elif kind == "CameraInfo":
        out["k"] = list(get(msg, "k", "K"))
        out["d"] = list(get(msg, "d", "D"))
        out["p"] = list(get(msg, "p", "P"))
        out["roi"] = [msg.roi.x_offset, msg.roi.y_offset, msg.roi.height, msg.roi.width, bool(msg.roi.do_rectify)]
    elif kind == "PointStamped":
        out["point"] = [msg.point.x, msg.point.y, msg.point.z]
    elif kind == "PoseStamped":
        p, q = msg.pose.position, msg.pose.orientation
        out["pose"] = [p.x, p.y, p.z, q.x, q.y, q.z, q.w]
    return out


def main(path):
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[Ros1DecoderFactory(), Ros2DecoderFactory()])
        header = reader.get_header()
        summary = reader.get_summary()
        counts = summary.statistics.channel_message_counts if summary and summary.statistics else {}
        channels = []
        for cid, channel in sorted(summary.channels.items()) if summary else []:
            schema = summary.schemas.get(channel.schema_id)
            channels.append(
                {
                    "topic": channel.topic,
                    "schema": schema.name if schema else "",
                    "schema_encoding": schema.encoding if schema else "",
                    "message_encoding": channel.message_encoding,
                    "count": counts.get(cid, 0),
                }
            )
        messages = []
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            entry = {"topic": channel.topic, "log_time": message.log_time, "schema": schema.name}
            entry.update(summarize(schema.name, decoded))
            messages.append(entry)
    json.dump({"profile": header.profile, "channels": channels, "messages": messages}, sys.stdout)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: read_with_official.py FILE.mcap")
    main(sys.argv[1])

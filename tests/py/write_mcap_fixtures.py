#!/usr/bin/env python3
"""Independent MCAP writer for the ingest tests.

Writes recordings with the Python `mcap` package (JSON channels) and
`mcap-ros2-support` (ROS 2 CDR, serialized from the message definitions by that
package's own encoder), so the Rust reader is tested against files it did not
write itself. Values follow closed-form formulas of the sample index k that the
Rust test (tests/py_fixtures.rs) recomputes independently.

    python tests/py/write_mcap_fixtures.py OUT_DIR

Files (N = 500 samples per topic, 100 Hz, log time T0 + k * 10 ms):
  json_zstd.mcap   JSON (jsonschema) /py/motor_current {"value": mc(k)},
                   /py/hook_load {"value": hl(k), "unit": "kN"}; zstd chunks
  json_none.mcap   same content, uncompressed chunks
  ros2_imu.mcap    sensor_msgs/msg/Imu /py/imu (linear_acceleration = imu(k),
                   header.stamp = log time - 2 ms) and std_msgs/msg/Float64
                   /py/rpm (data = rpm(k)); zstd chunks
  ros2_lz4.mcap    same content, lz4 chunks
  json_no_repeat.mcap  json_zstd's content written with repeat_schemas=False and
                   repeat_channels=False: the summary holds statistics and chunk
                   indexes but no Schema or Channel record
  json_died.mcap   json_zstd's data section only (DataEnd included), without
                   summary, footer or trailing magic: a recorder that died
  json_died_mid_chunk.mcap  json_zstd cut in the middle of its last chunk;
                   json_died_mid_chunk.json gives the messages per topic in the
                   complete chunks before the cut, counted with the Python reader
"""

import json
import math
import sys
from pathlib import Path

from mcap.writer import CompressionType, Writer
from mcap_ros2.writer import Writer as Ros2Writer

N = 500
T0_NS = 1_700_000_000_000_000_000
STEP_NS = 10_000_000
STAMP_LAG_NS = 2_000_000


def mc(k):
    return 10.0 + 0.25 * k + 0.5 * math.sin(0.1 * k)


def hl(k):
    return 120.0 + (k % 13) * 0.5


def imu(k):
    return (float(k), -float(k), 9.80665 + 0.01 * k)


def rpm(k):
    return 60.0 + (k % 7)


SCALAR_SCHEMA = json.dumps(
    {
        "type": "object",
        "properties": {"value": {"type": "number"}, "unit": {"type": "string"}},
        "required": ["value"],
    }
).encode()

HEADER = """builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""

IMU_DEF = (
    """std_msgs/Header header
geometry_msgs/Quaternion orientation
float64[9] orientation_covariance
geometry_msgs/Vector3 angular_velocity
float64[9] angular_velocity_covariance
geometry_msgs/Vector3 linear_acceleration
float64[9] linear_acceleration_covariance
================================================================================
MSG: std_msgs/Header
"""
    + HEADER
    + """================================================================================
MSG: geometry_msgs/Quaternion
float64 x
float64 y
float64 z
float64 w
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
"""
)


def write_json(path, compression, **options):
    with open(path, "wb") as f:
        w = Writer(f, compression=compression, chunk_size=16 * 1024, **options)
        w.start(profile="", library="write_mcap_fixtures.py")
        sid = w.register_schema("py.Scalar", "jsonschema", SCALAR_SCHEMA)
        c_mc = w.register_channel("/py/motor_current", "json", sid)
        c_hl = w.register_channel("/py/hook_load", "json", sid)
        for k in range(N):
            t = T0_NS + k * STEP_NS
            w.add_message(c_mc, t, json.dumps({"value": mc(k)}).encode(), t, sequence=k)
            w.add_message(c_hl, t, json.dumps({"value": hl(k), "unit": "kN"}).encode(), t, sequence=k)
        w.finish()


def write_ros2(path, compression):
    with open(path, "wb") as f:
        w = Ros2Writer(f, compression=compression, chunk_size=16 * 1024)
        imu_schema = w.register_msgdef("sensor_msgs/msg/Imu", IMU_DEF)
        f64_schema = w.register_msgdef("std_msgs/msg/Float64", "float64 data\n")
        for k in range(N):
            t = T0_NS + k * STEP_NS
            stamp = t - STAMP_LAG_NS
            x, y, z = imu(k)
            msg = {
                "header": {"stamp": {"sec": stamp // 1_000_000_000, "nanosec": stamp % 1_000_000_000}, "frame_id": "imu_link"},
                "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
                "orientation_covariance": [0.0] * 9,
                "angular_velocity": {"x": 0.0, "y": 0.0, "z": 0.001 * k},
                "angular_velocity_covariance": [0.0] * 9,
                "linear_acceleration": {"x": x, "y": y, "z": z},
                "linear_acceleration_covariance": [0.0] * 9,
            }
            w.write_message("/py/imu", imu_schema, msg, log_time=t, publish_time=t, sequence=k)
            w.write_message("/py/rpm", f64_schema, {"data": rpm(k)}, log_time=t, publish_time=t, sequence=k)
        w.finish()


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "json_zstd.mcap", CompressionType.ZSTD)
    write_json(out / "json_none.mcap", CompressionType.NONE)
    write_ros2(out / "ros2_imu.mcap", CompressionType.ZSTD)
    write_ros2(out / "ros2_lz4.mcap", CompressionType.LZ4)
    write_json(out / "json_no_repeat.mcap", CompressionType.ZSTD, repeat_schemas=False, repeat_channels=False)
    write_died(out)
    print(f"wrote 7 fixtures to {out}")


def write_died(out):
    """Cuts json_zstd.mcap where a recorder that died would have left it."""
    import io

    from mcap.reader import make_reader

    full = (out / "json_zstd.mcap").read_bytes()
    summary = make_reader(io.BytesIO(full)).get_summary()
    # The footer (before the trailing 8-byte magic) starts with the summary section's offset.
    footer = full[-8 - 29 : -8]
    summary_start = int.from_bytes(footer[9:17], "little")
    (out / "json_died.mcap").write_bytes(full[:summary_start])
    chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    last = chunks[-1]
    cut = last.chunk_start_offset + last.chunk_length // 2
    (out / "json_died_mid_chunk.mcap").write_bytes(full[:cut])
    complete = {}
    for c in chunks[:-1]:
        for channel_id, n in _chunk_counts(full, c).items():
            topic = summary.channels[channel_id].topic
            complete[topic] = complete.get(topic, 0) + n
    (out / "json_died_mid_chunk.json").write_text(json.dumps({"messages_per_topic": complete, "cut": cut}))


def _chunk_counts(full, chunk_index):
    """Messages per channel in one chunk, read by the Python package's stream reader."""
    import io
    from mcap.exceptions import EndOfFile
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    start = chunk_index.chunk_start_offset
    stream = StreamReader(io.BytesIO(full[start : start + chunk_index.chunk_length]), skip_magic=True)
    counts = {}
    try:
        for record in stream.records:
            if isinstance(record, Message):
                counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
    except EndOfFile:  # the slice holds the one chunk record and nothing after it
        pass
    return counts


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Python peer for the MCAP read benchmark.

generate FILE [--messages N] [--channels C] [--encoding json|cdr]: recording
    with zstd chunks, C topics /surface/<channel> at 1 kHz each. json: schema
    encoding jsonschema, message encoding json, payload {"value": float}.
    cdr: profile ros2, std_msgs/msg/Float64 (ros2msg/cdr), payload 00 01 00 00 + f64 LE.
read FILE: make_reader + iter_messages, decode each message (json.loads and
    extract "value", or struct-unpack the CDR f64 at offset 4); prints one JSON
    line with messages/s (best of --repeat).
"""
import argparse
import json
import math
import struct
import sys
import time

CHANNELS = ["motor_current", "axial_acceleration", "rotary_speed", "hook_load", "surface_torque"]


def generate(path, messages, channels, encoding):
    from mcap.writer import CompressionType, Writer

    cdr = encoding == "cdr"
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile="ros2" if cdr else "", library="drilltwin-bench-python")
        if cdr:
            schema = w.register_schema(name="std_msgs/msg/Float64", encoding="ros2msg", data=b"float64 data")
        else:
            schema = w.register_schema(
                name="drilltwin/Scalar",
                encoding="jsonschema",
                data=json.dumps({"type": "object", "properties": {"value": {"type": "number"}}}).encode(),
            )
        ids = [
            w.register_channel(topic=f"/surface/{CHANNELS[c]}", message_encoding="cdr" if cdr else "json",
                               schema_id=schema)
            for c in range(channels)
        ]
        t0 = 1_700_000_000_000_000_000
        per = messages // channels
        for i in range(per):
            t = t0 + i * 1_000_000  # 1 kHz
            for c, cid in enumerate(ids):
                v = 100.0 * c + math.sin(i * 1e-3 * (c + 1))
                w.add_message(channel_id=cid, log_time=t, publish_time=t, sequence=i,
                              data=struct.pack("<4sd", b"\x00\x01\x00\x00", v) if cdr
                              else json.dumps({"value": v}).encode())
        w.finish()


def read(path, repeat):
    from mcap.reader import make_reader

    best = math.inf
    n = 0
    for _ in range(repeat):
        start = time.perf_counter()
        n = 0
        total = 0.0
        with open(path, "rb") as f:
            reader = make_reader(f)
            for _schema, channel, message in reader.iter_messages():
                if channel.message_encoding == "cdr":
                    total += struct.unpack_from("<d", message.data, 4)[0]
                else:
                    total += json.loads(message.data)["value"]
                n += 1
        best = min(best, time.perf_counter() - start)
    print(json.dumps({"impl": "python", "file": path, "messages_decoded": n,
                      "seconds": round(best, 6), "messages_per_s": round(n / best, 1)}))


def main():
    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest="cmd", required=True)
    g = sub.add_parser("generate")
    g.add_argument("file")
    g.add_argument("--messages", type=int, default=1_000_000)
    g.add_argument("--channels", type=int, default=5)
    g.add_argument("--encoding", choices=["json", "cdr"], default="json")
    r = sub.add_parser("read")
    r.add_argument("file")
    r.add_argument("--repeat", type=int, default=1)
    a = p.parse_args()
    if a.cmd == "generate":
        generate(a.file, a.messages, a.channels, a.encoding)
    else:
        read(a.file, a.repeat)


if __name__ == "__main__":
    sys.exit(main())

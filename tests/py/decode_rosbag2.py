#!/usr/bin/env python3
"""Independent CDR decoding of the rosbag2 sample recordings for the ingest tests.

Decodes every message of tests/data/mcap/rosbag2/*.mcap with the Python `mcap`
reader and the `mcap-ros2-support` decoder (which builds its decoder from each
channel's ros2msg schema text), and writes what it decoded, so that the Rust
test `rosbag2_samples_decode_like_mcap_ros2_support` (tests/py_fixtures.rs) can
compare its own CDR decoding value by value.

    python tests/py/decode_rosbag2.py OUT_DIR

Writes OUT_DIR/rosbag2_decoded.json:
  {"files": {"<file name>": [{"topic", "schema", "log_time", "publish_time",
   "sequence", "fields": [[path, value], ...]}, ...]}}
Fields are flattened in declaration order (nested messages as `a.b`, array and
sequence elements as `a.3`). Each value is tagged so nothing is lost in JSON:
{"int": n} (integers, bytes, chars), {"bool": b}, {"str": s} and
{"f64_bits": n} (the IEEE-754 bits of the decoded float as an unsigned
integer; float32 fields are widened to float64 by the decoder, which is exact),
so floats compare bit for bit.
"""

import json
import struct
import sys
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

SAMPLES = Path(__file__).resolve().parent.parent / "data" / "mcap" / "rosbag2"


def tag(v):
    if isinstance(v, bool):
        return {"bool": v}
    if isinstance(v, int):
        return {"int": v}
    if isinstance(v, float):
        return {"f64_bits": struct.unpack("<Q", struct.pack("<d", v))[0]}
    if isinstance(v, str):
        return {"str": v}
    raise TypeError(f"unexpected leaf {type(v).__name__}: {v!r}")


def flatten(path, v, out):
    """Appends [path, tagged value] for every leaf of `v` in declaration order."""
    slots = getattr(type(v), "__slots__", None)
    if slots is not None:
        for name in slots:
            flatten(f"{path}.{name}" if path else name, getattr(v, name), out)
    elif isinstance(v, (bytes, bytearray)):
        for i, b in enumerate(v):
            out.append([f"{path}.{i}", {"int": b}])
    elif isinstance(v, (list, tuple)):
        for i, x in enumerate(v):
            flatten(f"{path}.{i}", x, out)
    else:
        out.append([path, tag(v)])


def decode_file(path):
    messages = []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            fields = []
            flatten("", decoded, fields)
            messages.append(
                {
                    "topic": channel.topic,
                    "schema": schema.name,
                    "log_time": message.log_time,
                    "publish_time": message.publish_time,
                    "sequence": message.sequence,
                    "fields": fields,
                }
            )
    return messages


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    files = {p.name: decode_file(p) for p in sorted(SAMPLES.glob("*.mcap"))}
    (out / "rosbag2_decoded.json").write_text(json.dumps({"files": files}))
    n = sum(len(m) for m in files.values())
    print(f"decoded {n} messages of {len(files)} rosbag2 samples into {out / 'rosbag2_decoded.json'}")


if __name__ == "__main__":
    main()

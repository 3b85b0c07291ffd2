"""Reads a folder's TensorBoard event files without aro's C++ code: its own
TFRecord framing and CRC-32C, Debian's python3-protobuf with the module
protoc generated from core/rl/tb_event.proto.

usage: read_event_files.py PROTO_PY_DIR EVENT_DIR OUT.json
OUT.json: {"versions": [file_version of each file], "restarts": [steps],
           "points": [[step, tag, value], ...] as TensorBoard shows them
           (a SessionLog START drops earlier points at steps >= its step)}
Exits 1 with a message on a bad CRC, a torn record or an undecodable event.
"""
import json
import os
import struct
import sys


def crc32c_table():
    table = []
    for i in range(256):
        c = i
        for _ in range(8):
            c = (c >> 1) ^ 0x82F63B78 if c & 1 else c >> 1
        table.append(c)
    return table


TABLE = crc32c_table()


def crc32c(data):
    c = 0xFFFFFFFF
    for b in data:
        c = TABLE[(c ^ b) & 0xFF] ^ (c >> 8)
    return c ^ 0xFFFFFFFF


def masked(data):
    c = crc32c(data)
    return (((c >> 15) | (c << 17)) + 0xA282EAD8) & 0xFFFFFFFF


def records(path):
    with open(path, "rb") as f:
        data = f.read()
    at = 0
    while at < len(data):
        if len(data) - at < 12:
            sys.exit(f"{path}: torn header at {at}")
        header = data[at:at + 8]
        (length,) = struct.unpack("<Q", header)
        (length_crc,) = struct.unpack("<I", data[at + 8:at + 12])
        if length_crc != masked(header):
            sys.exit(f"{path}: bad length CRC at {at}")
        body = data[at + 12:at + 12 + length]
        if len(body) != length or len(data) < at + 16 + length:
            sys.exit(f"{path}: torn record at {at}")
        (body_crc,) = struct.unpack("<I", data[at + 12 + length:at + 16 + length])
        if body_crc != masked(body):
            sys.exit(f"{path}: bad data CRC at {at}")
        yield body
        at += 16 + length


def main(proto_dir, event_dir, out_path):
    sys.path.insert(0, proto_dir)
    import tb_event_pb2  # generated at build time

    if struct.pack("<I", crc32c(b"123456789")) != struct.pack("<I", 0xE3069283):
        sys.exit("crc32c check value")
    out = {"versions": [], "restarts": [], "points": []}
    files = sorted(f for f in os.listdir(event_dir) if f.startswith("events.out.tfevents."))
    for name in files:
        for i, body in enumerate(records(os.path.join(event_dir, name))):
            event = tb_event_pb2.Event()
            event.ParseFromString(body)
            what = event.WhichOneof("what")
            if i == 0:
                out["versions"].append(event.file_version)
            elif what == "session_log":
                out["restarts"].append(event.step)
                out["points"] = [p for p in out["points"] if p[0] < event.step]
            elif what == "summary":
                for v in event.summary.value:
                    out["points"].append([event.step, v.tag, v.simple_value])
            else:
                sys.exit(f"{name}: event {i} holds {what}")
    with open(out_path, "w") as f:
        json.dump(out, f)


if __name__ == "__main__":
    main(*sys.argv[1:4])

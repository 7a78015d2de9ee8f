#!/usr/bin/env python3
"""Writes the seed corpora of the request, stream and manifest fuzzers from
real data (the head of CMU 01_01.bvh, a synthetic manifest, `dtfcn maps cmu`
from build/ when it is there), encoding the protobuf messages with protoc.
Rerun after changing the wire contract:
  /usr/bin/python3 tests/fuzz/make_seeds.py [BVH_DIR]
"""
import os
import struct
import subprocess
import sys

src = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
corpus = os.path.join(src, "tests", "fuzz", "corpus")
bvh_dir = sys.argv[1] if len(sys.argv) > 1 else "/usr/share/assimp/models/BVH"


def encode(message_type, text):
    return subprocess.run(["protoc", "-I", os.path.join(src, "proto"), "--encode=dtfcn.v1." + message_type,
                           "dtfcn/v1/segmenter.proto"], input=text.encode(), capture_output=True, check=True).stdout


def write(folder, name, data):
    os.makedirs(os.path.join(corpus, folder), exist_ok=True)
    with open(os.path.join(corpus, folder, name), "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())


def quoted(s):
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n").replace("\r", "\\r") + '"'


# The head of a real recording: its hierarchy and three frames.
with open(os.path.join(bvh_dir, "01_01.bvh"), encoding="latin-1") as f:
    text = f.read()
hierarchy, motion = text.split("MOTION", 1)
rows = motion.strip().splitlines()
frame_time = next(r for r in rows if r.startswith("Frame Time"))
values = [r for r in rows if r and r[0] in "-0123456789"][:3]
head = hierarchy + "MOTION\nFrames: 3\n" + frame_time + "\n" + "\n".join(values) + "\n"

write("request", "bvh_01_01_head.bin", encode("SegmentRequest", f'model: "walker" motion {{ name: "01_01.bvh" bvh: {quoted(head)} }}'))
joints = ["Hips", "Spine", "LeftUpLeg", "RightUpLeg"]
names = " ".join(f'joint_names: "{j}"' for j in joints)
positions = " ".join(f"positions: {0.5 * i}" for i in range(2 * len(joints) * 3))
write("request", "packed_2_frames.bin",
      encode("SegmentRequest", f'model: "walker" version: 3 motion {{ {names} frame_rate: 120 {positions} }}'))
write("request", "both_set.bin", encode("SegmentRequest", f'motion {{ bvh: "HIERARCHY" {names} }}'))
# A model of the canonical body (include_probabilities in the fuzzer): the
# head through the built-in map, and through a map given as text.
write("request", "canonical_bvh_head.bin", encode(
    "SegmentRequest", f'include_probabilities: true motion {{ name: "01_01.bvh" bvh: {quoted(head)} }}'))
cmu_map = subprocess.run([os.path.join(src, "build", "client", "cli", "dtfcn"), "maps", "cmu"], capture_output=True,
                         text=True).stdout if os.path.exists(os.path.join(src, "build", "client", "cli", "dtfcn")) else ""
if cmu_map:
    write("request", "canonical_map_text.bin", encode(
        "SegmentRequest",
        f'include_probabilities: true skeleton_map: {quoted(cmu_map)} motion {{ name: "01_01.bvh" bvh: {quoted(head)} }}'))


def framed(messages):
    return b"".join(struct.pack(">H", len(m)) + m for m in messages)


config = encode("StreamSegmentRequest", f"config {{ model: \"walker\" {names} frame_rate: 120 }}")
chunk = lambda first, n: encode("StreamSegmentRequest", f"frames {{ first_frame: {first} " +
                                " ".join(f"positions: {0.1 * i}" for i in range(n * len(joints) * 3)) + " }")
write("stream", "config_and_chunks.bin", framed([config, chunk(0, 2), chunk(2, 1), chunk(3, 4)]))
write("stream", "gap.bin", framed([config, chunk(0, 1), chunk(5, 1)]))
write("stream", "no_config.bin", framed([chunk(0, 1)]))
# Two performers; in the second chunk's second frame performer "b" is absent.
two = encode("StreamSegmentRequest", f'config {{ model: "walker" frame_rate: 120 '
             f'performers {{ name: "a" {names} }} performers {{ name: "b" {names} }} }}')
present = lambda first, absent: encode("StreamSegmentRequest", f"frames {{ first_frame: {first} " +
                                       " ".join(f"absent: {'true' if a else 'false'}" for a in absent) + " " +
                                       " ".join(f"positions: {0.1 * i}"
                                                for i in range(absent.count(False) * len(joints) * 3)) + " }")
write("stream", "two_performers.bin", framed([two, chunk(0, 1), present(1, [False, False, False, True])]))

write("manifest", "synthetic.json", """{
 "name": "synth",
 "label_names": ["standing", "left_step", "right_step"],
 "frame_rate": 60,
 "sequences": [
  {"motion": "seq_000.bvh", "labels": "seq_000.segments"},
  {"motion": "takes/seq_001.bvh", "labels": "takes/seq_001.frames"}
 ]
}
""")
write("manifest", "escapes.json", '{"label_names": ["a", "b"], "frame_rate": 30, "sequences": [{"motion": "../x.bvh", "labels": "/etc/y"}]}')

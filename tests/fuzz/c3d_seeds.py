#!/usr/bin/env python3
"""Writes the c3d_fuzzer seeds: the head of each real C3D file (header,
parameter section and as many whole frames as fit in MAX_LEN bytes), with the
header's last frame set to match, so that each seed parses completely.
SRC_DIR is searched recursively (tests/data/mocap: the C3D samples and the
gait trials, whose parameter sections hold every event layout and point-type
group the reader knows); the seeds live only in OUT_DIR.
  c3d_seeds.py SRC_DIR OUT_DIR [MAX_LEN]"""
import os
import struct
import sys

src, out = sys.argv[1], sys.argv[2]
max_len = int(sys.argv[3]) if len(sys.argv) > 3 else 32768
os.makedirs(out, exist_ok=True)
paths = sorted(os.path.join(d, f) for d, _, files in os.walk(src) for f in files if f.lower().endswith(".c3d"))
for path in paths:
    name = os.path.relpath(path, src).replace(os.sep, "__")
    data = bytearray(open(path, "rb").read())
    if data[(data[0] - 1) * 512 + 3] != 84:
        print(f"c3d_seeds: {name}: not Intel byte order; left out")
        continue
    points, analog, first, last = struct.unpack_from("<HHHH", data, 2)
    scale, = struct.unpack_from("<f", data, 12)
    data_block, = struct.unpack_from("<H", data, 16)
    start = (data_block - 1) * 512
    frame_bytes = (4 * points + analog) * (4 if scale < 0 else 2)
    frames = min(last - first + 1, (len(data) - start) // frame_bytes, (max_len - start) // frame_bytes)
    if frames < 1:
        print(f"c3d_seeds: {name}: no whole frame fits in {max_len} bytes; header and parameters only")
        frames = 0
    struct.pack_into("<H", data, 8, first + max(frames, 1) - 1)
    seed = data[: start + frames * frame_bytes]
    with open(os.path.join(out, name), "wb") as f:
        f.write(seed)
    print(f"c3d_seeds: {name}: {len(seed)} bytes, {frames} frames")

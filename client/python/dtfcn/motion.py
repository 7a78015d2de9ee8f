"""Turning what a caller has (a file, its bytes, an array) into a Motion message."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Optional, Sequence, Tuple, Union

import numpy as np

from dtfcn.v1 import motion_pb2

Source = Union[str, "os.PathLike[str]", bytes, bytearray, memoryview, np.ndarray, motion_pb2.Motion]


def file_kind(data: bytes, name: str = "") -> str:
    """'bvh' or 'c3d', from the name's extension or else the content: a C3D
    file's second byte is 0x50 (its header's parameter key), a BVH file
    starts with HIERARCHY."""
    suffix = Path(name).suffix.lower()
    if suffix in (".bvh", ".c3d"):
        return suffix[1:]
    if len(data) >= 2 and data[1] == 0x50:
        return "c3d"
    if data.lstrip()[:9].upper() == b"HIERARCHY":
        return "bvh"
    raise ValueError(f"{name or 'the bytes given'}: neither a BVH file (no HIERARCHY) nor a C3D file")


def frames_array(positions, joint_names: Sequence[str], what: str = "positions") -> np.ndarray:
    """positions as a C-contiguous float32 [T, J, 3] array; any float or
    integer array-like of that shape, in any memory order."""
    array = np.asarray(positions)
    if array.dtype.kind not in "fiu":
        raise ValueError(f"{what}: numbers needed, got an array of {array.dtype}")
    if array.ndim != 3 or array.shape[2] != 3:
        raise ValueError(f"{what}: shape (frames, joints, 3) needed, got {array.shape}")
    if array.shape[1] != len(joint_names):
        raise ValueError(f"{what}: {array.shape[1]} joints per frame but {len(joint_names)} joint names")
    return np.ascontiguousarray(array, dtype=np.float32)


def find_asf(amc: Path) -> Path:
    """The skeleton of an AMC take: NN.asf beside NN_MM*.amc (any case), else
    the only .asf in its folder, as the dtfcn tool finds it."""
    subject = amc.stem.split("_")[0].lower()
    folder = amc.parent
    asfs = sorted(p for p in folder.iterdir() if p.suffix.lower() == ".asf")
    for p in asfs:
        if p.stem.lower() in (subject, amc.stem.lower()):
            return p
    if len(asfs) == 1:
        return asfs[0]
    raise ValueError(f"{amc}: no skeleton for the take: looked for {folder / (subject + '.asf')} and found "
                     f"{len(asfs) or 'no'} other .asf files in its folder; pass asf=PATH")


def is_file_source(source) -> bool:
    """A path, a file's bytes or a Motion, as opposed to an array of positions."""
    return isinstance(source, (str, os.PathLike, bytes, bytearray, memoryview, motion_pb2.Motion))


def to_motion(source: Source, *, name: Optional[str] = None,
              asf: Optional[Union[str, "os.PathLike[str]"]] = None) -> motion_pb2.Motion:
    """The Motion message of a BVH, C3D or AMC path (an AMC with its ASF
    skeleton: `asf`, else the one beside it), a file's bytes, or a Motion."""
    if isinstance(source, motion_pb2.Motion):
        return source
    if isinstance(source, (str, os.PathLike)):
        path = Path(source)
        data = path.read_bytes()
        motion = motion_pb2.Motion(name=name or path.name)
        if path.suffix.lower() == ".amc":
            motion.amc = data
            motion.asf = Path(asf).read_bytes() if asf is not None else find_asf(path).read_bytes()
            return motion
        setattr(motion, file_kind(data, path.name), data)
        return motion
    data = bytes(source)
    motion = motion_pb2.Motion(name=name or "")
    setattr(motion, file_kind(data), data)
    return motion


def array_motion(positions, joint_names: Optional[Sequence[str]], frame_rate: Optional[float],
                 name: Optional[str] = None) -> Tuple[motion_pb2.Motion, np.ndarray]:
    """For a (frames, joints, 3) array: the Motion without its positions, and
    the positions as float32 (the caller writes them packed, in one copy)."""
    if joint_names is None or frame_rate is None:
        raise ValueError("an array of positions needs joint_names and frame_rate")
    if not frame_rate > 0:
        raise ValueError(f"frame_rate must be > 0, got {frame_rate}")
    array = frames_array(positions, joint_names)
    return motion_pb2.Motion(joint_names=list(joint_names), frame_rate=float(frame_rate), name=name or ""), array

"""What the server answers, as plain dataclasses and numpy arrays."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import List, Optional, Sequence

import numpy as np


@dataclass(frozen=True)
class Segment:
    """A run of one label: frames [start_frame, end_frame) of the take."""
    label: str
    start_frame: int
    end_frame: int
    confidence: float
    start_seconds: float
    end_seconds: float

    @property
    def frames(self) -> int:
        return self.end_frame - self.start_frame


@dataclass
class Segmentation:
    """A take segmented: one label per input frame and their runs."""
    model: str
    version: int
    frame_rate: float
    frame_labels: np.ndarray            # (T,) str
    segments: List[Segment]
    unknown: np.ndarray                 # (T,) bool; empty without a novelty model
    novelty: np.ndarray                 # (T,) float32; empty without a novelty model
    novelty_threshold: float
    probabilities: Optional[np.ndarray]  # (T, K) float32 when asked for
    label_names: List[str]              # the K columns of probabilities (empty without them)
    model_frames: int
    skeleton_map: str
    absent_points: List[str]

    @property
    def num_frames(self) -> int:
        return len(self.frame_labels)


@dataclass(frozen=True)
class Performer:
    """One performer of a live capture: its name (unique in the capture),
    the joint or marker names of its frames, and optionally its own skeleton
    map and model (default: the capture's)."""
    name: str
    joint_names: Sequence[str]
    skeleton_map: str = ""
    model: Optional[str] = None
    version: int = 0


@dataclass
class StreamReady:
    """The first message of a stream: the session's model and its timing.
    In a capture of several performers, `performers` holds one per performer."""
    model: str
    version: int
    label_names: List[str]
    lookahead_frames: int
    history_frames: int
    model_frame_rate: float
    skeleton_map: str
    absent_points: List[str]
    performer: Optional[str] = None
    performers: List["StreamReady"] = field(default_factory=list)


@dataclass
class LabelUpdate:
    """Labels of `frames` (stream frame numbers, ascending). Final labels
    never change; provisional ones (final=False) are superseded by later
    updates of the same frames."""
    frames: np.ndarray          # (n,) int64
    labels: List[str]
    confidences: np.ndarray     # (n,) float32
    final: bool
    novelty: np.ndarray         # (n,) float32 or empty
    unknown: np.ndarray         # (n,) bool or empty
    performer: Optional[str] = None

    @property
    def first_frame(self) -> int:
        return int(self.frames[0]) if len(self.frames) else -1


@dataclass
class SegmentEvent:
    """A run opened (segment.end_frame == 0: not known yet) or closed."""
    kind: str                   # "open" or "close"
    segment: Segment
    performer: Optional[str] = None


@dataclass(frozen=True)
class ModelVersion:
    version: int
    state: str                  # LOADING, READY, ERROR
    reason: str


@dataclass(frozen=True)
class ModelStatus:
    name: str
    versions: List[ModelVersion]


@dataclass
class ModelCard:
    """The card of a model version: what it labels and what it needs. `proto`
    is the whole dtfcn.v1.ModelCard (training, cross-validation, lineage)."""
    name: str
    version: int
    label_names: List[str]
    joint_names: List[str]
    frame_rate: float
    body: str
    lookahead_frames: int
    receptive_field_frames: int
    proto: object

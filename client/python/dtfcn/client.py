"""The client of dtfcn-server: segment takes, stream live captures, read models and health."""
from __future__ import annotations

import os

import threading
import time
from array import array
from bisect import bisect_left
from typing import Callable, Iterable, Iterator, List, Mapping, Optional, Sequence, Union

import grpc
import numpy as np

from dtfcn import _wire
from dtfcn.errors import Error, Unavailable, from_rpc_error
from dtfcn.motion import Source, array_motion, frames_array, is_file_source, to_motion
from dtfcn.results import (LabelUpdate, ModelCard, ModelStatus, ModelVersion, Performer, Segment, SegmentEvent,
                           Segmentation, StreamReady)
from dtfcn.v1 import segmenter_pb2

_SEGMENTER = "/dtfcn.v1.Segmenter/"
_HEALTH_CHECK = "/grpc.health.v1.Health/Check"
_HEALTH_STATES = {0: "UNKNOWN", 1: "SERVING", 2: "NOT_SERVING", 3: "SERVICE_UNKNOWN"}
_VERSION_STATES = {v.number: v.name for v in segmenter_pb2.ModelVersionStatus.State.DESCRIPTOR.values}
# Field numbers the client writes by hand (proto/dtfcn/v1/segmenter.proto, motion.proto).
_SEGMENT_REQUEST_MOTION, _MOTION_POSITIONS = 3, 1
_STREAM_REQUEST_FRAMES, _CHUNK_FIRST_FRAME, _CHUNK_POSITIONS, _CHUNK_ABSENT = 2, 1, 2, 3


def _identity(data: bytes) -> bytes:
    return data


Update = Union[StreamReady, LabelUpdate, SegmentEvent]


class Client:
    """A connection to one dtfcn-server.

    address: "host:port". tls: False (plaintext), True (TLS with the system's
    roots), a path to a PEM CA file, or grpc.ChannelCredentials (e.g. from
    tls_credentials() for mutual TLS). timeout: seconds per unary call
    (streams have none unless given). retries: how often a unary call is
    tried again when the server answers UNAVAILABLE (it is starting or
    draining; every unary call is safe to repeat), waiting as its
    dtfcn-retry-after-ms trailer says or backing off from 0.2 s. Other errors,
    and streams, are never retried: a stream's state is on the server.
    """

    def __init__(self, address: str, *, tls: Union[bool, str, grpc.ChannelCredentials] = False,
                 timeout: float = 60.0, retries: int = 3, options: Sequence = ()):
        options = [("grpc.max_receive_message_length", 256 << 20), ("grpc.max_send_message_length", 256 << 20),
                   *options]
        credentials = tls_credentials(tls) if isinstance(tls, str) else (
            grpc.ssl_channel_credentials() if tls is True else tls or None)
        self._channel = (grpc.secure_channel(address, credentials, options) if credentials
                         else grpc.insecure_channel(address, options))
        self.address = address
        self.timeout = timeout
        self.retries = retries
        self._segment = self._channel.unary_unary(_SEGMENTER + "Segment", request_serializer=_identity,
                                                  response_deserializer=segmenter_pb2.SegmentResponse.FromString)
        self._stream = self._channel.stream_stream(
            _SEGMENTER + "StreamSegment", request_serializer=_identity,
            response_deserializer=segmenter_pb2.StreamSegmentResponse.FromString)
        self._list = self._channel.unary_unary(_SEGMENTER + "ListModels",
                                               request_serializer=segmenter_pb2.ListModelsRequest.SerializeToString,
                                               response_deserializer=segmenter_pb2.ListModelsResponse.FromString)
        self._get = self._channel.unary_unary(_SEGMENTER + "GetModel",
                                              request_serializer=segmenter_pb2.GetModelRequest.SerializeToString,
                                              response_deserializer=segmenter_pb2.GetModelResponse.FromString)
        self._health = self._channel.unary_unary(_HEALTH_CHECK, request_serializer=_identity,
                                                 response_deserializer=_identity)

    def close(self) -> None:
        self._channel.close()

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- unary calls -------------------------------------------------------

    def segment(self, source: Source, *, model: Optional[str] = None, version: int = 0,
                skeleton_map: Optional[str] = None, probabilities: bool = False,
                joint_names: Optional[Sequence[str]] = None, frame_rate: Optional[float] = None,
                name: Optional[str] = None, disable_unknown: bool = False,
                timeout: Optional[float] = None, asf: Optional[Union[str, "os.PathLike[str]"]] = None) -> Segmentation:
        """Segments a whole take. source: a BVH, C3D or AMC path (an AMC's ASF
        skeleton: `asf`, else the one beside it), a file's bytes, a
        dtfcn.v1.Motion, or a (frames, joints, 3) array of any float or
        integer type and memory order (with joint_names and frame_rate).
        model: None for the server's only model."""
        if is_file_source(source):
            motion, positions = to_motion(source, name=name, asf=asf), None
        else:
            motion, positions = array_motion(source, joint_names, frame_rate, name)
        request = segmenter_pb2.SegmentRequest(model=model or "", version=version, motion=motion,
                                               include_probabilities=probabilities, skeleton_map=skeleton_map or "",
                                               disable_unknown=disable_unknown).SerializeToString()
        if positions is not None and positions.size:
            request += _wire.length_delimited(_SEGMENT_REQUEST_MOTION,
                                              _wire.packed_floats(_MOTION_POSITIONS, positions.ravel()))
        response = self._unary(self._segment, request, timeout)
        return _segmentation(response)

    def models(self, timeout: Optional[float] = None) -> List[ModelStatus]:
        """Every model the server has, with its versions' states."""
        response = self._unary(self._list, segmenter_pb2.ListModelsRequest(), timeout)
        return [ModelStatus(m.name, [ModelVersion(v.version, _VERSION_STATES.get(v.state, str(v.state)), v.reason)
                                     for v in m.versions]) for m in response.models]

    def model(self, name: Optional[str] = None, version: int = 0, timeout: Optional[float] = None) -> ModelCard:
        """The card of a model's version (0: the latest ready one)."""
        card = self._unary(self._get, segmenter_pb2.GetModelRequest(model=name or "", version=version), timeout).card
        return ModelCard(card.model_name, card.version, list(card.label_names), list(card.joint_names),
                         card.frame_rate, card.body, card.architecture.lookahead_frames,
                         card.architecture.receptive_field_frames, card)

    def health(self, service: str = "", timeout: Optional[float] = None) -> str:
        """The standard gRPC health check: "SERVING", "NOT_SERVING" or
        "SERVICE_UNKNOWN". service "" is the process (liveness);
        "dtfcn.v1.Segmenter" is serving once a model version is ready and
        until the server drains (readiness)."""
        request = _wire.length_delimited(1, service.encode()) if service else b""
        return _HEALTH_STATES.get(_wire.read_varint_field(self._unary(self._health, request, timeout), 1), "UNKNOWN")

    def ready(self, timeout: Optional[float] = None) -> bool:
        return self.health("dtfcn.v1.Segmenter", timeout) == "SERVING"

    # -- streams -----------------------------------------------------------

    def stream(self, frames: Iterable, *, joint_names: Sequence[str], frame_rate: float,
               model: Optional[str] = None, version: int = 0, skeleton_map: Optional[str] = None,
               provisional: bool = False, disable_unknown: bool = False,
               timeout: Optional[float] = None) -> Iterator[Update]:
        """Segments a live take as its frames come. frames: an iterable of
        (joints, 3) arrays (one frame per message, as capture systems send)
        or (n, joints, 3) arrays (n frames per message). Yields a StreamReady
        first, then LabelUpdate and SegmentEvent as the server sends them; a
        frame's final label comes once lookahead_frames more have been sent.
        The final labels equal segment() of the same frames."""
        config = segmenter_pb2.StreamConfig(model=model or "", version=version, joint_names=list(joint_names),
                                            frame_rate=frame_rate, provisional_labels=provisional,
                                            skeleton_map=skeleton_map or "", disable_unknown=disable_unknown)

        def chunks():
            first = 0
            for item in frames:
                block = np.asarray(item)
                block = frames_array(block[np.newaxis] if block.ndim == 2 else block, joint_names,
                                     f"frame {first}")
                if len(block):
                    yield _chunk(first, block.ravel())
                    first += len(block)

        return self._run_stream(config, chunks, frame_rate,
                                lambda performer, first, n, final: np.arange(first, first + n), [], timeout)

    def capture(self, frames: Iterable, *, performers: Sequence[Performer], frame_rate: float,
                model: Optional[str] = None, version: int = 0, provisional: bool = False,
                disable_unknown: bool = False, timeout: Optional[float] = None) -> Iterator[Update]:
        """Segments a live capture of several performers in one stream: each
        item of frames is one capture frame, a mapping of performer name to
        its (joints, 3) array, or a sequence in the order of performers; a
        performer that is absent from the frame (left the volume, lost by
        the tracker) is None or missing. Yields as stream() does, each update
        naming its performer; an absent frame gets no label, and each
        performer's final labels equal segment() of its present frames."""
        if not performers:
            raise ValueError("a capture needs at least one performer")
        config = segmenter_pb2.StreamConfig(model=model or "", version=version, frame_rate=frame_rate,
                                            provisional_labels=provisional, disable_unknown=disable_unknown)
        for p in performers:
            config.performers.add(name=p.name, joint_names=list(p.joint_names), skeleton_map=p.skeleton_map,
                                  model=p.model or "", version=p.version)
        present = [_PresentFrames() for _ in performers]
        names = [p.name for p in performers]

        def chunks():
            for t, item in enumerate(frames):
                if isinstance(item, Mapping):
                    unknown = set(item) - set(names)
                    if unknown:
                        raise ValueError(f"frame {t}: no performer named {sorted(unknown)[0]!r} in the capture")
                    item = [item.get(n) for n in names]
                elif len(item) != len(performers):
                    raise ValueError(f"frame {t}: {len(item)} performers given, the capture has {len(performers)}")
                blocks = []
                for p, (performer, block) in enumerate(zip(performers, item)):
                    if block is not None:
                        blocks.append(frames_array(np.asarray(block)[np.newaxis], performer.joint_names,
                                                   f"frame {t}, performer {performer.name}").ravel())
                        present[p].append(t)
                absent = [block is None for block in item]
                yield _chunk(t, np.concatenate(blocks) if blocks else np.zeros(0, np.float32),
                             absent if any(absent) else None)

        return self._run_stream(config, chunks, frame_rate,
                                lambda performer, first, n, final: present[performer].take(first, n, final), names,
                                timeout)

    # -- plumbing ----------------------------------------------------------

    def _unary(self, method, request, timeout: Optional[float]):
        timeout = self.timeout if timeout is None else timeout
        for attempt in range(self.retries + 1):
            try:
                return method(request, timeout=timeout)
            except grpc.RpcError as rpc_error:
                error = from_rpc_error(rpc_error)
                if not isinstance(error, Unavailable) or attempt == self.retries:
                    raise error from None
                time.sleep(error.retry_after if error.retry_after is not None else 0.2 * 2 ** attempt)
        raise AssertionError("unreachable")

    def _run_stream(self, config, chunks: Callable[[], Iterator[bytes]], frame_rate: float,
                    frames_of: Callable[[int, int, int, bool], np.ndarray], names: List[str],
                    timeout: Optional[float]) -> Iterator[Update]:
        failure: List[BaseException] = []
        calls = []

        def requests():
            # Runs on a gRPC thread: a bad frame ends the call, and the
            # caller gets that error rather than CANCELLED.
            yield _wire.length_delimited(1, config.SerializeToString())
            try:
                yield from chunks()
            except Exception as error:  # noqa: BLE001 (handed to the caller below)
                failure.append(error)
                if calls:
                    calls[0].cancel()

        call = self._stream(requests(), timeout=timeout)
        calls.append(call)
        try:
            for response in call:
                yield from _updates(response, frame_rate, frames_of, names)
        except grpc.RpcError as rpc_error:
            if failure:
                raise failure[0] from None
            raise from_rpc_error(rpc_error) from None
        finally:
            call.cancel()
        if failure:
            raise failure[0]


class _PresentFrames:
    """The stream frames a performer is present in, in order: labels name
    the performer's n-th present frame from a stream frame on. Frames before
    the last final label are dropped as they can no longer be named."""

    def __init__(self):
        self._frames = array("q")
        self._lock = threading.Lock()

    def append(self, frame: int) -> None:
        with self._lock:
            self._frames.append(frame)

    def take(self, first: int, n: int, final: bool) -> np.ndarray:
        with self._lock:
            start = bisect_left(self._frames, first)
            out = np.array(self._frames[start:start + n], dtype=np.int64)
            if final and start > 4096:  # provisional labels start at or after the final ones
                del self._frames[:start]
        return out


def tls_credentials(ca: Optional[str] = None, cert: Optional[str] = None,
                    key: Optional[str] = None) -> grpc.ChannelCredentials:
    """TLS credentials from PEM files: the CA of the server's certificate
    (None: the system's roots) and, for mutual TLS, a client certificate and
    its key."""
    def read(path):
        return open(path, "rb").read() if path else None
    if (cert is None) != (key is None):
        raise ValueError("mutual TLS needs both cert and key")
    return grpc.ssl_channel_credentials(read(ca), read(key), read(cert))


def _chunk(first: int, positions: np.ndarray, absent=None) -> bytes:
    body = _wire.int_field(_CHUNK_FIRST_FRAME, first) + _wire.packed_floats(_CHUNK_POSITIONS, positions)
    if absent is not None:
        body += _wire.packed_bools(_CHUNK_ABSENT, absent)
    return _wire.length_delimited(_STREAM_REQUEST_FRAMES, body)


def _segment(s, frame_rate: float) -> Segment:
    return Segment(s.label, s.start_frame, s.end_frame, s.confidence, s.start_frame / frame_rate,
                   s.end_frame / frame_rate)


def _segmentation(r) -> Segmentation:
    probabilities = None
    if r.probabilities.num_labels:
        probabilities = np.array(r.probabilities.values, dtype=np.float32).reshape(-1, r.probabilities.num_labels)
    rate = r.frame_rate or 1.0
    return Segmentation(
        model=r.model, version=r.version, frame_rate=r.frame_rate, frame_labels=np.array(r.frame_labels, dtype=str),
        segments=[_segment(s, rate) for s in r.segments], unknown=np.array(r.frame_unknown, dtype=bool),
        novelty=np.array(r.frame_novelty, dtype=np.float32), novelty_threshold=r.novelty_threshold,
        probabilities=probabilities, label_names=list(r.probabilities.label_names), model_frames=r.model_frames,
        skeleton_map=r.skeleton_map, absent_points=list(r.absent_points))


def _ready(r, performer: Optional[str] = None) -> StreamReady:
    return StreamReady(r.model, r.version, list(r.label_names), r.lookahead_frames, r.history_frames,
                       r.model_frame_rate, r.skeleton_map, list(r.absent_points), performer or r.performer or None,
                       [_ready(p) for p in r.performers])


def _label_update(u, frames_of, names) -> LabelUpdate:
    performer = u.performer if names else 0
    return LabelUpdate(frames_of(performer, u.first_frame, len(u.labels), u.final), list(u.labels),
                       np.array(u.confidences, dtype=np.float32), u.final, np.array(u.novelty, dtype=np.float32),
                       np.array(u.unknown, dtype=bool), names[performer] if names else None)


def _updates(response, frame_rate: float, frames_of, names) -> Iterator[Update]:
    kind = response.WhichOneof("message")
    if kind == "ready":
        yield _ready(response.ready)
    elif kind == "labels":
        yield _label_update(response.labels, frames_of, names)
    elif kind == "label_updates":
        for u in response.label_updates.updates:
            yield _label_update(u, frames_of, names)
    elif kind == "event":
        e = response.event
        yield SegmentEvent("open" if e.kind == segmenter_pb2.SegmentEvent.OPEN else "close",
                           _segment(e.segment, frame_rate), names[e.performer] if names else None)

"""The dtfcn package against a real dtfcn-server: every call, the errors, streams."""
import os
import random
import subprocess
import threading
import time

import numpy as np
import pytest

import dtfcn
from pathlib import Path

from conftest import BVH, MAX_FRAMES, Server, free_port


def walk(frames: int, joints: int, seed: int) -> np.ndarray:
    """A smooth (frames, joints, 3) float64 motion, the same for a seed."""
    rng = np.random.default_rng(seed)
    base = rng.normal(0, 30, (1, joints, 3))
    phase = rng.uniform(0, 6.28, (1, joints, 3))
    t = np.arange(frames, dtype=np.float64)[:, None, None]
    return base + 8 * np.sin(t / (15 + seed) + phase) + 0.05 * t


# -- health and models ------------------------------------------------------

def test_health_is_serving_for_the_process_and_the_segmenter(client):
    assert client.health() == "SERVING"
    assert client.health("dtfcn.v1.Segmenter") == "SERVING"
    assert client.ready()


def test_an_unknown_health_service_is_not_found(client):
    with pytest.raises(dtfcn.NotFound) as caught:
        client.health("no.such.Service")
    assert caught.value.code.name == "NOT_FOUND"


def test_models_lists_every_model_with_its_ready_version(client):
    models = {m.name: m for m in client.models()}
    assert sorted(models) == ["anybody", "walker"]
    assert [(v.version, v.state) for v in models["walker"].versions] == [(1, "READY")]


def test_model_gives_the_card(client):
    card = client.model("walker")
    assert (card.name, card.version) == ("walker", 1)
    assert len(card.joint_names) == 31 and "Hips" in card.joint_names
    assert card.frame_rate > 0 and card.label_names
    assert card.proto.architecture.name == "dtfcn"
    assert client.model("anybody").body == "canonical"


def test_an_unknown_model_is_not_found_and_named(client):
    with pytest.raises(dtfcn.NotFound) as caught:
        client.model("nobody")
    assert "nobody" in caught.value.message
    with pytest.raises(dtfcn.NotFound):
        client.segment(BVH, model="nobody")


# -- segment ----------------------------------------------------------------

def test_segment_a_bvh_path(client):
    card = client.model("walker")
    result = client.segment(BVH, model="walker")
    assert (result.model, result.version, result.num_frames) == ("walker", 1, 2752)
    assert result.frame_rate == pytest.approx(120, rel=1e-5)  # 01_01's Frame Time: 0.008333
    assert result.frame_labels.shape == (2752,)
    assert set(result.frame_labels) <= set(card.label_names) | {"unknown", "no_data"}
    assert result.segments[0].start_frame == 0 and result.segments[-1].end_frame == 2752
    for a, b in zip(result.segments, result.segments[1:]):
        assert a.end_frame == b.start_frame
    s = result.segments[-1]
    rate = result.frame_rate
    assert s.end_seconds == pytest.approx(2752 / rate) and s.start_seconds == pytest.approx(s.start_frame / rate)
    assert list(result.frame_labels[s.start_frame:s.end_frame]) == [s.label] * s.frames
    assert result.probabilities is None


def test_segment_file_bytes_equal_the_path(client, c3d):
    by_path = client.segment(BVH, model="walker")
    by_bytes = client.segment(BVH.read_bytes(), model="walker")
    assert list(by_bytes.frame_labels) == list(by_path.frame_labels)
    c3d_path = client.segment(c3d, model="anybody")
    c3d_bytes = client.segment(c3d.read_bytes(), model="anybody")
    assert c3d_path.num_frames > 100 and c3d_path.skeleton_map
    assert list(c3d_bytes.frame_labels) == list(c3d_path.frame_labels)


def test_an_amc_take_reads_with_its_skeleton_beside_it_or_named(client, tmp_path):
    cmu = Path(os.environ["DTFCN_CMU"])
    beside = client.segment(cmu / "amc" / "13_11_forward_jump.amc", model="anybody")
    assert beside.num_frames == 415 and beside.skeleton_map == "cmu-asf"
    alone = tmp_path / "13_11_forward_jump.amc"
    alone.write_bytes((cmu / "amc" / "13_11_forward_jump.amc").read_bytes())
    with pytest.raises(ValueError, match="no skeleton for the take"):
        client.segment(alone, model="anybody")
    named = client.segment(alone, model="anybody", asf=cmu / "amc" / "13.asf")
    assert list(named.frame_labels) == list(beside.frame_labels)


def test_segment_with_probabilities(client):
    result = client.segment(BVH, model="walker", probabilities=True)
    p = result.probabilities
    assert p.shape == (2752, len(result.label_names)) and p.dtype == np.float32
    assert result.label_names == client.model("walker").label_names
    np.testing.assert_allclose(p.sum(axis=1), 1, atol=1e-3)


def test_arrays_of_any_float_type_and_memory_order_give_the_same_labels(client, walker_joints):
    motion = walk(400, len(walker_joints), seed=1)
    reference = client.segment(motion.astype(np.float32), joint_names=walker_joints, frame_rate=120,
                               model="walker", probabilities=True)
    wide = np.repeat(motion, 2, axis=0)[::2]  # a strided view, not C-contiguous
    assert not wide.flags.c_contiguous
    for variant in (motion, np.asfortranarray(motion), wide, motion.astype(np.float16).astype(np.float64)):
        result = client.segment(variant, joint_names=walker_joints, frame_rate=120, model="walker",
                                probabilities=True)
        assert result.num_frames == 400
        if variant.dtype == np.float64 and not np.array_equal(variant, motion):
            continue  # the float16 round trip is other data; it only has to be read
        assert list(result.frame_labels) == list(reference.frame_labels)
        np.testing.assert_array_equal(result.probabilities, reference.probabilities)


def test_an_array_lacking_a_joint_the_model_needs_is_refused_naming_it(client, walker_joints):
    names = [j for j in walker_joints if j != "LeftFoot"]
    with pytest.raises(dtfcn.InvalidArgument) as caught:
        client.segment(walker(len(names)), joint_names=names, frame_rate=120, model="walker")
    assert "LeftFoot" in caught.value.message


def walker(joints: int) -> np.ndarray:
    return walk(200, joints, seed=2)


def test_an_array_whose_shape_disagrees_with_its_names_is_refused_before_sending(client, walker_joints):
    with pytest.raises(ValueError, match="31 joint names"):
        client.segment(walk(100, 30, seed=3), joint_names=walker_joints, frame_rate=120)
    with pytest.raises(ValueError, match="shape"):
        client.segment(np.zeros((100, 31)), joint_names=walker_joints, frame_rate=120)
    with pytest.raises(ValueError, match="frame_rate"):
        client.segment(walk(100, 31, seed=3), joint_names=walker_joints)


def test_a_take_over_the_servers_limit_is_refused_naming_it(client, walker_joints):
    too_long = walk(MAX_FRAMES + 100, len(walker_joints), seed=4).astype(np.float32)
    with pytest.raises(dtfcn.ResourceExhausted) as caught:
        client.segment(too_long, joint_names=walker_joints, frame_rate=120, model="walker")
    assert str(MAX_FRAMES) in caught.value.message


def test_bytes_that_are_no_motion_file_are_refused(client):
    with pytest.raises(ValueError, match="neither a BVH"):
        client.segment(b"hello world")
    with pytest.raises(dtfcn.InvalidArgument):
        client.segment(b"HIERARCHY\nROOT Hips {", model="walker")


# -- streams ----------------------------------------------------------------

def final_labels(updates, performer=None):
    frames, labels, closed = [], [], []
    for u in updates:
        if isinstance(u, dtfcn.LabelUpdate) and u.final and u.performer == performer:
            frames.extend(u.frames.tolist())
            labels.extend(u.labels)
        elif isinstance(u, dtfcn.SegmentEvent) and u.kind == "close" and u.performer == performer:
            closed.append(u.segment)
    return frames, labels, closed


@pytest.mark.parametrize("seed", [11, 12])
def test_a_stream_in_random_chunks_equals_segment(client, walker_joints, seed):
    motion = walk(700, len(walker_joints), seed=seed)
    whole = client.segment(motion, joint_names=walker_joints, frame_rate=120, model="walker")
    rng = random.Random(seed)
    chunks, t = [], 0
    while t < len(motion):
        n = rng.choice([1, 1, 2, 3, 7, 40])
        chunk = motion[t:t + n]
        chunks.append(chunk[0] if len(chunk) == 1 and rng.random() < 0.5 else chunk)  # (J, 3) or (n, J, 3)
        t += n
    updates = list(client.stream(iter(chunks), joint_names=walker_joints, frame_rate=120, model="walker"))
    ready = updates[0]
    assert isinstance(ready, dtfcn.StreamReady) and ready.model == "walker" and ready.lookahead_frames > 0
    frames, labels, closed = final_labels(updates)
    assert frames == list(range(700))
    assert labels == list(whole.frame_labels)
    assert [(s.label, s.start_frame, s.end_frame) for s in closed] == \
        [(s.label, s.start_frame, s.end_frame) for s in whole.segments]


def test_a_bad_frame_mid_stream_raises_its_own_error(client, walker_joints):
    frames = [np.zeros((len(walker_joints), 3))] * 5 + [np.zeros((3, 3))]
    with pytest.raises(ValueError, match="frame 5"):
        list(client.stream(iter(frames), joint_names=walker_joints, frame_rate=120, model="walker"))


def test_a_stream_of_an_unknown_model_is_not_found(client, walker_joints):
    with pytest.raises(dtfcn.NotFound):
        list(client.stream(iter([]), joint_names=walker_joints, frame_rate=120, model="nobody"))


def test_a_capture_of_two_performers_equals_segment_of_each_ones_present_frames(client, walker_joints):
    a, b = walk(500, 31, seed=21), walk(500, 31, seed=22)
    away = set(range(120, 190)) | {300, 301}
    frames = [{"a": a[t], **({} if t in away else {"b": b[t]})} for t in range(500)]
    performers = [dtfcn.Performer("a", walker_joints), dtfcn.Performer("b", walker_joints)]
    updates = list(client.capture(iter(frames), performers=performers, frame_rate=120, model="walker"))
    ready = updates[0]
    assert [p.performer for p in ready.performers] == ["a", "b"]
    present_b = [t for t in range(500) if t not in away]
    for name, motion, present in (("a", a, list(range(500))), ("b", b, present_b)):
        whole = client.segment(motion[present], joint_names=walker_joints, frame_rate=120, model="walker")
        got_frames, labels, _ = final_labels(updates, name)
        assert got_frames == present, name
        assert labels == list(whole.frame_labels), name


def test_a_capture_frame_naming_no_performer_of_it_is_refused(client, walker_joints):
    performers = [dtfcn.Performer("a", walker_joints)]
    with pytest.raises(ValueError, match="'z'"):
        list(client.capture(iter([{"z": np.zeros((31, 3))}]), performers=performers, frame_rate=120,
                            model="walker"))


# -- connections: retries, TLS ---------------------------------------------

def test_unavailable_is_raised_when_no_server_listens():
    with dtfcn.Client(f"127.0.0.1:{free_port()}", retries=0, timeout=5) as c:
        with pytest.raises(dtfcn.Unavailable):
            c.health()


def test_unary_calls_are_retried_while_the_server_is_unavailable():
    port = free_port()
    started = []
    threading.Timer(0.3, lambda: started.append(Server(port=port))).start()
    try:
        with dtfcn.Client(f"127.0.0.1:{port}", retries=8, timeout=30) as c:
            assert c.segment(BVH, model="walker").num_frames == 2752
    finally:
        time.sleep(0.3)
        for s in started:
            assert s.stop() == 0


def test_tls_with_the_servers_ca(tmp_path):
    ec = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"]
    run = lambda *args: subprocess.run(args, cwd=tmp_path, check=True, capture_output=True)  # noqa: E731
    run("openssl", "req", "-x509", *ec, "-keyout", "ca.key", "-out", "ca.pem", "-days", "2", "-subj", "/CN=ca")
    run("openssl", "req", *ec, "-keyout", "server.key", "-out", "server.csr", "-subj", "/CN=localhost")
    (tmp_path / "san.ext").write_text("subjectAltName=DNS:localhost,IP:127.0.0.1")
    run("openssl", "x509", "-req", "-in", "server.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial",
        "-out", "server.pem", "-days", "2", "-extfile", "san.ext")
    server = Server("--tls_cert", str(tmp_path / "server.pem"), "--tls_key", str(tmp_path / "server.key"))
    try:
        server.wait_listening()
        with dtfcn.Client(server.address, tls=str(tmp_path / "ca.pem")) as c:
            assert c.health() == "SERVING"
            assert c.segment(BVH, model="walker").num_frames == 2752
        with dtfcn.Client(server.address, retries=0, timeout=5) as plain:
            with pytest.raises(dtfcn.Unavailable):
                plain.health()
    finally:
        assert server.stop() == 0

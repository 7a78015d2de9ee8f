"""dtfcn: the Python client of dtfcn-server.

    import dtfcn
    with dtfcn.Client("127.0.0.1:8500") as client:
        result = client.segment("take.bvh")
        for s in result.segments:
            print(s.label, s.start_seconds, s.end_seconds)
"""
from dtfcn.client import Client, tls_credentials
from dtfcn.errors import (DeadlineExceeded, Error, FailedPrecondition, InvalidArgument, NotFound, ResourceExhausted,
                          Unavailable)
from dtfcn.results import (LabelUpdate, ModelCard, ModelStatus, ModelVersion, Performer, Segment, SegmentEvent,
                           Segmentation, StreamReady)

__all__ = [
    "Client", "tls_credentials",
    "Error", "InvalidArgument", "NotFound", "FailedPrecondition", "ResourceExhausted", "Unavailable",
    "DeadlineExceeded",
    "Segmentation", "Segment", "Performer", "StreamReady", "LabelUpdate", "SegmentEvent", "ModelStatus",
    "ModelVersion", "ModelCard",
]

"""Errors of the client: each carries the gRPC status code and the server's message."""
from __future__ import annotations

from typing import Optional

import grpc

RETRY_AFTER_TRAILER = "dtfcn-retry-after-ms"


class Error(Exception):
    """A call failed. `code` is the gRPC status code, `message` the server's
    own text (it names the field, joint or limit at fault), `retry_after` the
    seconds the server asked the caller to wait before trying again (from
    its dtfcn-retry-after-ms trailer), or None."""

    def __init__(self, code: grpc.StatusCode, message: str, retry_after: Optional[float] = None):
        super().__init__(f"{code.name}: {message}")
        self.code = code
        self.message = message
        self.retry_after = retry_after


class InvalidArgument(Error):
    """The request is wrong (a joint count, a missing joint, a bad file)."""


class NotFound(Error):
    """No such model or version."""


class FailedPrecondition(Error):
    """The request is well formed but does not fit the model (e.g. its body)."""


class ResourceExhausted(Error):
    """The server is at capacity or the take is over a limit; see retry_after."""


class Unavailable(Error):
    """The server cannot take calls now (starting, draining, unreachable)."""


class DeadlineExceeded(Error):
    """The call took longer than its timeout."""


_BY_CODE = {
    grpc.StatusCode.INVALID_ARGUMENT: InvalidArgument,
    grpc.StatusCode.NOT_FOUND: NotFound,
    grpc.StatusCode.FAILED_PRECONDITION: FailedPrecondition,
    grpc.StatusCode.RESOURCE_EXHAUSTED: ResourceExhausted,
    grpc.StatusCode.UNAVAILABLE: Unavailable,
    grpc.StatusCode.DEADLINE_EXCEEDED: DeadlineExceeded,
}


def from_rpc_error(error: grpc.RpcError) -> Error:
    """The Error (subclass by code) for a failed call."""
    code = error.code() if hasattr(error, "code") else grpc.StatusCode.UNKNOWN
    message = error.details() if hasattr(error, "details") else str(error)
    retry_after = None
    trailers = error.trailing_metadata() if hasattr(error, "trailing_metadata") else None
    for key, value in trailers or ():
        if key == RETRY_AFTER_TRAILER:
            try:
                retry_after = int(value) / 1000.0
            except ValueError:
                pass
    return _BY_CODE.get(code, Error)(code, message or "", retry_after)

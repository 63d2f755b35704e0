"""Exceptions: every failed call to sltuned raises an :class:`SltuneError`.

The daemon's message is kept verbatim (for INVALID_ARGUMENT it names the field
and its allowed range, e.g. ``spec.num_patterns must be in [2, 32], got 99``),
and so is the gRPC status code. Each code has its own subclass, so callers can write
``except sltune.NotFound:``.
"""

from __future__ import annotations

import grpc



class SltuneError(Exception):
    """A call to sltuned failed.

    Attributes:
        code: the gRPC status code (``grpc.StatusCode``).
        message: the daemon's message, as sent.
        call: the RPC that failed, e.g. ``"CreateSession"``.
    """

    code: grpc.StatusCode = grpc.StatusCode.UNKNOWN

    def __init__(self, message: str, *, code: grpc.StatusCode | None = None, call: str = ""):
        self.message = message
        if code is not None:
            self.code = code
        self.call = call
        prefix = f"{call}: " if call else ""
        super().__init__(f"{prefix}{self.code.name}: {message}")


def _subclass(name: str, code: grpc.StatusCode, doc: str) -> type:
    return type(name, (SltuneError,), {"code": code, "__doc__": doc})


InvalidArgument = _subclass("InvalidArgument", grpc.StatusCode.INVALID_ARGUMENT,
                            "A field is out of its range; the message names it and the range.")
NotFound = _subclass("NotFound", grpc.StatusCode.NOT_FOUND, "No such session, rig or checkpoint.")
FailedPrecondition = _subclass("FailedPrecondition", grpc.StatusCode.FAILED_PRECONDITION,
                               "Valid, but the object's state forbids it (a busy rig, a finished session).")
Unauthenticated = _subclass("Unauthenticated", grpc.StatusCode.UNAUTHENTICATED,
                            "A TCP listener without the right bearer token (token_file).")
PermissionDenied = _subclass("PermissionDenied", grpc.StatusCode.PERMISSION_DENIED, "Not allowed.")
ResourceExhausted = _subclass("ResourceExhausted", grpc.StatusCode.RESOURCE_EXHAUSTED,
                              "The daemon is at a limit (e.g. one calibration at a time).")
Unavailable = _subclass("Unavailable", grpc.StatusCode.UNAVAILABLE, "No daemon answers at the address.")
DeadlineExceeded = _subclass("DeadlineExceeded", grpc.StatusCode.DEADLINE_EXCEEDED, "The call's timeout passed.")
Cancelled = _subclass("Cancelled", grpc.StatusCode.CANCELLED, "The call was cancelled.")
AlreadyExists = _subclass("AlreadyExists", grpc.StatusCode.ALREADY_EXISTS, "It exists already.")
Aborted = _subclass("Aborted", grpc.StatusCode.ABORTED, "Aborted.")
OutOfRange = _subclass("OutOfRange", grpc.StatusCode.OUT_OF_RANGE, "Out of range.")
Unimplemented = _subclass("Unimplemented", grpc.StatusCode.UNIMPLEMENTED,
                          "The daemon does not have this call (an older sltuned).")
Internal = _subclass("Internal", grpc.StatusCode.INTERNAL, "The daemon failed inside.")
DataLoss = _subclass("DataLoss", grpc.StatusCode.DATA_LOSS, "Data was lost or corrupted.")
Unknown = _subclass("Unknown", grpc.StatusCode.UNKNOWN, "An error of no known kind.")

# One home for the list of codes: the subclasses defined above.
_BY_CODE = {cls.code: cls for cls in SltuneError.__subclasses__()}
__all__ = ["SltuneError", *(cls.__name__ for cls in _BY_CODE.values())]


def from_rpc_error(error: grpc.RpcError, call: str) -> SltuneError:
    """The exception for a failed gRPC call (the code's subclass)."""
    code = error.code() if hasattr(error, "code") else grpc.StatusCode.UNKNOWN
    message = (error.details() if hasattr(error, "details") else None) or str(error)
    return _BY_CODE.get(code, SltuneError)(message, code=code, call=call)

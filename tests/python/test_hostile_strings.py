"""Every string field of every Tuner request, with a megabyte and with control
characters, against a real sltuned (issue 27; docs/reliability.md).

Written from the API's descriptors alone, so a field added to proto/ is walked
without an edit here. Each call must come back as the API promises: never
INTERNAL or UNKNOWN, a message of at most 1 KiB that echoes at most 64 bytes
of the value and holds no control character (C0, DEL, C1), and a daemon that
answers the next call.
"""

import grpc
import pytest
from google.protobuf import json_format

from sltune.v1 import field_limits_pb2, tuner_pb2, version_pb2

SERVICE = tuner_pb2.DESCRIPTOR.services_by_name["Tuner"]
UNKNOWN_SESSION = {"session_id": "s-20000101-000000-zzzz"}
# A request each RPC takes, or refuses for a reason of its own: the hostile
# value replaces one field of it at a time.
BASES = {
    "GetRig": {"spec": "sim:board"},
    "CheckRig": {"spec": "sim:board", "measure_support": False},
    "CreateSession": {"rig": "sim:board"},
    "EstimateCost": {"rig": "sim:board"},
    "Evaluate": {"rig": "sim:board", "patterns": {"code": "gray"}, "decoder": {"spec": "zncc"}},
    "Decode": {"patterns": {"code": "gray", "num_patterns": 4}, "decoder": {"spec": "zncc"}, "num_columns": 64},
    "Calibrate": {"rig": "sim:board", "scripted_poses": [0]},
    "Scan": {"rig": "sim:objects", "patterns": {"code": "gray"}},
}
MEGABYTE = "A" * 1_000_000
# C0 (an OSC title sequence, CR LF), DEL, C1 in UTF-8 (U+009B: CSI), then a run
# that shows how much of the value a message echoes.
CONTROL = "\x1b]0;pwned\x07\r\n\x7f\u009b2J" + "Z" * 300
# How much of a value a message may echo: 64 bytes (core::kMaxShownBytes), 200
# of a rig spec, whose options are what a message about it is about
# (core::kMaxShownRigSpecBytes).
MAX_SHOWN, MAX_SHOWN_RIG_SPEC = 64, 200
MAX_DEPTH = 6  # message nesting the walk follows (the API nests 4 deep)
STREAMING = ("WatchSession", "Calibrate", "ShowOnRig")


def string_paths(descriptor):
    """(path, field) of every string field reachable from `descriptor`; a path
    is a list of field descriptors. Iterative, and no message type twice on one path."""
    found, pending = [], [([], descriptor)]
    while pending:
        prefix, message = pending.pop()
        for field in message.fields:
            path = prefix + [field]
            if field.type == field.TYPE_STRING:
                found.append(path)
            elif field.type == field.TYPE_MESSAGE and len(path) < MAX_DEPTH:
                if field.message_type not in [f.message_type for f in prefix]:
                    pending.append((path, field.message_type))
    return found


def with_value(request, path, value):
    """Sets the field at `path` of `request` to `value` (a new element of a
    repeated message or string field, a key of a map)."""
    message = request
    for field in path[:-1]:
        container = getattr(message, field.name)
        if field.label == field.LABEL_REPEATED:
            if field.message_type.GetOptions().map_entry:  # a map: the walk reached its entry's key
                getattr(message, field.name)[value] = 0 if path[-1].name == "key" else None
                return
            message = container.add()
        else:
            message = container
    last = path[-1]
    if last.label == last.LABEL_REPEATED:
        getattr(message, last.name).append(value)
    else:
        setattr(message, last.name, value)


def has_control_character(text):
    return any(ord(c) < 0x20 or 0x7F <= ord(c) <= 0x9F for c in text)


def call(channel, method, request):
    """The call's status code and details (OK, "" when it succeeded)."""
    name = f"/{SERVICE.full_name}/{method.name}"
    response_type = {"VersionInfo": version_pb2.VersionInfo}.get(method.output_type.name) or \
        getattr(tuner_pb2, method.output_type.name)
    kwargs = dict(request_serializer=lambda m: m.SerializeToString(), response_deserializer=response_type.FromString)
    try:
        if method.name not in STREAMING:
            channel.unary_unary(name, **kwargs)(request, timeout=120)
        else:
            for _ in channel.unary_stream(name, **kwargs)(request, timeout=120):
                pass
    except grpc.RpcError as error:
        return error.code(), error.details() or ""
    return grpc.StatusCode.OK, ""


def cases():
    for method in SERVICE.methods:
        for path in string_paths(method.input_type):
            for label, value in (("1MB", MEGABYTE), ("control", CONTROL)):
                yield pytest.param(method, path, value, id=f"{method.name}:{'.'.join(f.name for f in path)}:{label}")


@pytest.fixture(scope="module")
def channel(daemon):
    with grpc.insecure_channel(daemon[0], options=[("grpc.max_send_message_length", 8 << 20)]) as c:
        yield c


def test_the_walk_covers_every_rpc_that_takes_a_string():
    walked = {method.name for method in SERVICE.methods if string_paths(method.input_type)}
    assert walked >= {"GetRig", "CheckRig", "CreateSession", "StartSession", "WatchSession", "GetPatterns",
                      "Evaluate", "Decode", "EstimateCost", "Calibrate", "Scan"}, walked
    assert len(list(cases())) > 150


@pytest.mark.parametrize("method,path,value", list(cases()))
def test_a_hostile_string_gets_a_bounded_terminal_safe_answer(channel, method, path, value):
    request_type = getattr(tuner_pb2, method.input_type.name)
    request = json_format.ParseDict(BASES.get(method.name, UNKNOWN_SESSION if "session_id" in
                                              request_type.DESCRIPTOR.fields_by_name else {}), request_type())
    with_value(request, path, value)
    code, details = call(channel, method, request)
    where = ".".join(f.name for f in path)
    assert code not in (grpc.StatusCode.INTERNAL, grpc.StatusCode.UNKNOWN), f"{method.name} {where}: {details}"
    assert len(details.encode()) <= 1024, details[:200]
    assert not has_control_character(details), repr(details[:300])
    rig_spec = path[-1].name == "rig" or (method.name in ("GetRig", "CheckRig") and path[-1].name == "spec")
    shown = MAX_SHOWN_RIG_SPEC if rig_spec else MAX_SHOWN
    assert "Z" * (shown + 1) not in details and "A" * (shown + 1) not in details, details[:300]
    options = path[-1].GetOptions()
    if value is MEGABYTE and options.Extensions[field_limits_pb2.id]:
        assert code == grpc.StatusCode.INVALID_ARGUMENT and f"{path[-1].name}: must be an id" in details, details
    elif value is MEGABYTE and options.Extensions[field_limits_pb2.max_bytes] < len(MEGABYTE):
        assert code == grpc.StatusCode.INVALID_ARGUMENT, f"{where}: {code} {details[:200]}"
        assert f"{path[-1].name}: at most" in details, details
    # The daemon is still there.
    assert call(channel, SERVICE.methods_by_name["GetVersion"], tuner_pb2.GetVersionRequest())[0] == grpc.StatusCode.OK


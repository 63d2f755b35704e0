"""Dataclasses made from the daemon's protobuf messages, and enum names as text.

The fields of :class:`sltune.RigInfo`, :class:`sltune.RigCheckReport`, ... are
the messages' own (proto/sltune/v1/tuner.proto documents each): the classes are
made from the message descriptors, so that the .proto stays the one home of
their fields. Enum fields become the value's name without its prefix
(``RIG_STATE_AVAILABLE`` -> ``"AVAILABLE"``), repeated fields tuples, message
fields the dataclass of that message when there is one (else the protobuf
message), unset optional fields None. Every instance keeps its message as
``proto`` (not compared, not shown).
"""

from __future__ import annotations

import dataclasses
import re
from typing import Optional

from google.protobuf.descriptor import FieldDescriptor

from .errors import InvalidArgument

_PYTHON_TYPES = {
    FieldDescriptor.CPPTYPE_INT32: int, FieldDescriptor.CPPTYPE_INT64: int,
    FieldDescriptor.CPPTYPE_UINT32: int, FieldDescriptor.CPPTYPE_UINT64: int,
    FieldDescriptor.CPPTYPE_DOUBLE: float, FieldDescriptor.CPPTYPE_FLOAT: float,
    FieldDescriptor.CPPTYPE_BOOL: bool, FieldDescriptor.CPPTYPE_ENUM: str,
}
_BY_MESSAGE: dict = {}  # message full name -> its dataclass


def _enum_prefix(enum) -> str:
    """``RigState`` -> ``"RIG_STATE_"`` (the proto style guide's value prefix)."""
    return re.sub(r"(?<!^)(?=[A-Z])", "_", enum.name).upper() + "_"


def enum_text(enum, number: int) -> str:
    """The name of enum value ``number`` without its prefix; the number when unknown."""
    value = enum.values_by_number.get(number)
    return value.name.removeprefix(_enum_prefix(enum)) if value is not None else str(number)


def enum_number(enum, text: str, field: str) -> int:
    """The enum value named ``text`` in any case, with or without its prefix
    (``"running"``, ``"RUNNING"``, ``"SESSION_STATE_RUNNING"``); InvalidArgument
    naming ``field`` and the allowed names otherwise."""
    prefix = _enum_prefix(enum)
    numbers = {v.name.removeprefix(prefix): v.number for v in enum.values if not v.name.endswith("_UNSPECIFIED")}
    number = numbers.get(str(text).upper().removeprefix(prefix))
    if number is not None:
        return number
    raise InvalidArgument(f"{field}: {str(text)[:40]!r} is not one of " + ", ".join(n.lower() for n in numbers),
                          call=field.split(".")[0].split("[")[0])


def _annotation(field) -> type:
    if field.message_type is not None:
        base = _BY_MESSAGE.get(field.message_type.full_name, object)
    elif field.type == FieldDescriptor.TYPE_BYTES:
        base = bytes
    else:
        base = _PYTHON_TYPES.get(field.cpp_type, str)
    if field.label == FieldDescriptor.LABEL_REPEATED:
        return tuple
    return Optional[base] if field.message_type is not None or field.has_presence else base


def message_dataclass(message_class, doc: str, name: Optional[str] = None) -> type:
    """A frozen dataclass with the fields of ``message_class`` (a generated protobuf
    class) and ``proto``; ``from_proto(message)`` makes one."""
    descriptor = message_class.DESCRIPTOR
    fields = [(f.name, _annotation(f)) for f in descriptor.fields]
    fields.append(("proto", message_class, dataclasses.field(repr=False, compare=False)))
    cls = dataclasses.make_dataclass(name or descriptor.name, fields, frozen=True)
    cls.__doc__ = doc + f"\n\nFields: those of sltune.v1.{descriptor.name} (proto/sltune/v1)."
    cls.__module__ = "sltune.types"
    cls.from_proto = staticmethod(lambda message: from_message(cls, message))
    _BY_MESSAGE[descriptor.full_name] = cls
    return cls


def _value(field, value):
    if field.message_type is not None:
        cls = _BY_MESSAGE.get(field.message_type.full_name)
        return cls.from_proto(value) if cls is not None else value
    if field.enum_type is not None:
        return enum_text(field.enum_type, value)
    if field.type == FieldDescriptor.TYPE_BYTES:
        return bytes(value)
    return value


def from_message(cls, message):
    """``cls`` (made by :func:`message_dataclass`) holding ``message``'s values."""
    values = {}
    for field in message.DESCRIPTOR.fields:
        value = getattr(message, field.name)
        if field.label == FieldDescriptor.LABEL_REPEATED:
            values[field.name] = tuple(_value(field, item) for item in value)
        elif (field.message_type is not None or field.has_presence) and not message.HasField(field.name):
            values[field.name] = None
        else:
            values[field.name] = _value(field, value)
    return cls(**values, proto=message)

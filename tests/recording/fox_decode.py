"""Decode a recorded protobuf message with the schema stored in the file (its FileDescriptorSet,
as foxglove-sdk registered it), using Google's protobuf runtime: an independent check that the
bytes are what the official schema says."""

from __future__ import annotations

from typing import Any

import jsonschema
from google.protobuf import descriptor_pb2, descriptor_pool, json_format, message_factory
from mcap.reader import make_reader


def decode(schema_name: str, schema_data: bytes, data: bytes) -> dict[str, Any]:
    """The message as a dict (protobuf JSON mapping, field names as in the .proto)."""
    files = descriptor_pb2.FileDescriptorSet.FromString(schema_data)
    pool = descriptor_pool.DescriptorPool()
    for proto in files.file:
        pool.Add(proto)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))
    message = cls.FromString(data)
    assert cls.FromString(message.SerializeToString()) == message
    return json_format.MessageToDict(message, preserving_proto_field_name=True,
                                     always_print_fields_with_no_presence=True)


def read_all(path) -> list[tuple[str, str, dict[str, Any]]]:
    """Every message of a finalised file as (topic, schema name, decoded body); JSON messages
    are validated against their own JSON schema with ``jsonschema`` on the way."""
    import json

    out = []
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if channel.message_encoding == "protobuf":
                assert schema.encoding == "protobuf"
                body = decode(schema.name, schema.data, message.data)
            else:
                assert (schema.encoding, channel.message_encoding) == ("jsonschema", "json")
                body = json.loads(message.data)
                jsonschema.validate(body, json.loads(schema.data))
            out.append((channel.topic, schema.name, body))
    return out

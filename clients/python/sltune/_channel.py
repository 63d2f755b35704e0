"""The connection to sltuned, resolved as the ``sltune`` CLI resolves it
(clients/src/connection.cc): the address from the argument, else
``$SLTUNE_SERVER``, else the daemon's default socket; a unix socket is plain
(its file mode is the access control), TCP is TLS with a bearer token.
"""

from __future__ import annotations

import os
import stat

import grpc

# Pattern sets, maps and uploaded frames exceed gRPC's 4 MB default (as the CLI).
_MAX_MESSAGE_BYTES = 256 << 20


def default_socket_address() -> str:
    """The first socket that exists of ``$RUNTIME_DIRECTORY/sltuned.sock``,
    ``$XDG_RUNTIME_DIR/sltune/sltuned.sock`` and ``/run/sltune/sltuned.sock``
    (the daemon's own order); when none exists, the first of them."""
    candidates = []
    if os.environ.get("RUNTIME_DIRECTORY"):
        candidates.append(os.environ["RUNTIME_DIRECTORY"] + "/sltuned.sock")
    if os.environ.get("XDG_RUNTIME_DIR"):
        candidates.append(os.environ["XDG_RUNTIME_DIR"] + "/sltune/sltuned.sock")
    candidates.append("/run/sltune/sltuned.sock")
    for path in candidates:
        try:
            if stat.S_ISSOCK(os.stat(path).st_mode):
                return "unix:" + path
        except OSError:
            pass
    return "unix:" + candidates[0]


def resolve_server(server: str | None) -> str:
    """``server`` when given, else ``$SLTUNE_SERVER``, else :func:`default_socket_address`.

    A bare path (``/run/x.sock``, ``./x.sock``) is a Unix socket, as ``sltuned
    --listen`` takes it (gRPC would read it as a host name); the CLI does the same.
    """
    address = server or os.environ.get("SLTUNE_SERVER") or ""
    if not address:
        return default_socket_address()
    if address.startswith(("/", "./", "../")):
        return "unix:" + address
    return address


def is_unix_address(address: str) -> bool:
    return address.startswith("unix:")


def read_token(token_file: str | None) -> str:
    """The bearer token from ``token_file``, else ``$SLTUNE_TOKEN_FILE``, else none."""
    path = token_file or os.environ.get("SLTUNE_TOKEN_FILE") or ""
    if not path:
        return ""
    with open(path, encoding="utf-8") as f:
        return f.read(64 << 10).strip()


def open_channel(address: str, tls_ca: str | None, tls_server_name: str | None) -> grpc.Channel:
    options = [("grpc.max_receive_message_length", _MAX_MESSAGE_BYTES),
               ("grpc.max_send_message_length", _MAX_MESSAGE_BYTES)]
    if is_unix_address(address):
        return grpc.insecure_channel(address, options=options)
    roots = None
    if tls_ca:
        with open(tls_ca, "rb") as f:
            roots = f.read(1 << 20)
    if tls_server_name:
        options.append(("grpc.ssl_target_name_override", tls_server_name))
    return grpc.secure_channel(address, grpc.ssl_channel_credentials(root_certificates=roots), options=options)

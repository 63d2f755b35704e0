"""Failed calls raise the status code's exception with the daemon's message."""

import grpc
import pytest

import sltune


def test_a_bad_field_raises_invalid_argument_naming_it(client):
    with pytest.raises(sltune.InvalidArgument) as caught:
        client.start("sim:board", num_patterns=99)
    assert caught.value.code == grpc.StatusCode.INVALID_ARGUMENT
    assert "num_patterns" in caught.value.message and "[2, 32]" in caught.value.message
    assert caught.value.call == "CreateSession"
    assert isinstance(caught.value, sltune.SltuneError)


def test_an_unknown_spec_field_is_refused_before_any_call(client):
    with pytest.raises(TypeError, match="unknown spec field 'num_paterns'.*num_patterns"):
        client.start("sim:board", num_paterns=4)


def test_an_unknown_session_raises_not_found_naming_it(client):
    with pytest.raises(sltune.NotFound, match="s-20000101-000000-zzzz"):
        client.session("s-20000101-000000-zzzz")
    with pytest.raises(sltune.NotFound):
        list(sltune.Session(client, "s-20000101-000000-zzzz").watch())


def test_an_unknown_rig_raises_with_its_name(client):
    with pytest.raises(sltune.SltuneError, match="sim:no-such-scene"):
        client.start("sim:no-such-scene")


def test_tcp_needs_the_bearer_token(tcp_daemon):
    address, ca, token = tcp_daemon
    with sltune.Client(address, tls_ca=ca, tls_server_name="localhost") as anonymous:
        with pytest.raises(sltune.Unauthenticated) as caught:
            anonymous.sessions()
        assert caught.value.code == grpc.StatusCode.UNAUTHENTICATED
    with sltune.Client(address, token_file=token, tls_ca=ca, tls_server_name="localhost") as authorised:
        assert authorised.version().api == "sltune.v1"
        assert authorised.sessions() == []


def test_the_token_comes_from_the_environment_like_the_clis(tcp_daemon, monkeypatch):
    address, ca, token = tcp_daemon
    monkeypatch.setenv("SLTUNE_SERVER", address)
    monkeypatch.setenv("SLTUNE_TOKEN_FILE", token)
    with sltune.Client(tls_ca=ca, tls_server_name="localhost") as client:
        assert client.address == address
        assert client.version().api == "sltune.v1"


def test_no_daemon_raises_unavailable(tmp_path):
    with sltune.Client("unix:" + str(tmp_path / "nobody.sock")) as client:
        with pytest.raises(sltune.Unavailable):
            client.version()


def test_a_bare_socket_path_reaches_the_daemon_as_the_clis_does(daemon):
    """A bare path is a unix socket, for the Python client as for the CLI (issue 33)."""
    address, _ = daemon
    assert address.startswith("unix:")
    with sltune.Client(address[len("unix:"):]) as client:
        assert client.version().api == "sltune.v1"
    assert sltune._channel.resolve_server("./x.sock") == "unix:./x.sock"
    assert sltune._channel.resolve_server("host:50051") == "host:50051"

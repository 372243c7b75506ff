"""The client message schema and the token helpers."""

import pytest

from jvtrack.server import protocol


def test_valid_messages_pass():
    assert protocol.parse_client_message('{"type": "ping"}') == {"type": "ping"}
    assert protocol.parse_client_message('{"type": "ping", "id": 3}')["id"] == 3
    msg = protocol.parse_client_message('{"type": "hello", "token": "t", "client": "quest"}')
    assert msg == {"type": "hello", "token": "t", "client": "quest"}


@pytest.mark.parametrize("raw, code", [
    ('{"type": "hello", "token": 5}', "bad_field"),
    ('{"type": "ping", "id": 1.5}', "bad_field"),
    ('{"type": "ping", "id": null}', "bad_field"),
    ('{"type": 3}', "unknown_type"),
    ('"ping"', "not_object"),
    ("", "not_json"),
    ("\u00e9" * (protocol.MAX_MESSAGE_BYTES // 2 + 1), "too_large"),  # counted in UTF-8 bytes
    (b'{"type": "ping"}', "binary"),
])
def test_invalid_messages_name_the_problem(raw, code):
    with pytest.raises(protocol.ClientMessageError) as e:
        protocol.parse_client_message(raw)
    assert e.value.code == code


def test_query_token_and_comparison():
    assert protocol.query_token("/ws?token=a%2Fb&x=1") == "a/b"
    assert protocol.query_token("/ws") is None
    assert protocol.token_matches("abc", "abc")
    assert not protocol.token_matches("abc", "abd")
    assert not protocol.token_matches("abc", None)
    assert not protocol.token_matches("abc", 123)

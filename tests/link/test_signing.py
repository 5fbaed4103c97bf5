"""MAVLink 2 signing: key files, and a keyed SITL refusing unsigned / wrongly signed uploads."""

from __future__ import annotations

import hashlib

import pytest
from click.testing import CliRunner

from groundplanner.cli import main
from groundplanner.errors import InputError, LinkError
from groundplanner.link import Link, load_signing_key, parse_signing_key, upload_mission
from groundplanner.link.mavsdk_peer import free_udp_port
from groundplanner.link.mission_server import ServerPolicy
from groundplanner.link.sitl import Sitl
from groundplanner.scenario import load_mission

from linktools import FAST, flight_mission

KEY_A = bytes(range(32))
KEY_B = hashlib.sha256(b"another vehicle").digest()


def test_hex_key_and_passphrase(tmp_path):
    assert parse_signing_key(KEY_A.hex()) == KEY_A
    assert parse_signing_key(KEY_A.hex().upper() + "\n") == KEY_A
    # a passphrase: SHA-256 of its UTF-8 bytes, as MAVProxy's `signing setup`
    assert parse_signing_key("correct horse battery staple") == \
        hashlib.sha256(b"correct horse battery staple").digest()
    p = tmp_path / "k"
    p.write_text("  s3cret phrase \n\n")
    assert load_signing_key(p) == hashlib.sha256(b"s3cret phrase").digest()


@pytest.mark.parametrize("content, match", [
    (b"", "empty"),
    (b"\n  \n", "empty"),
    (b"one\ntwo\n", "2 non-empty lines"),
    (("ab" * 31).encode(), "62 characters"),
    (("ab" * 33).encode(), "66 characters"),
    (bytes(range(32)), "not UTF-8|control"),
    (b"pass\x07word", "control"),
])
def test_bad_key_files_are_refused(tmp_path, content, match):
    p = tmp_path / "key"
    p.write_bytes(content)
    with pytest.raises(InputError, match=match) as err:
        load_signing_key(p)
    assert str(p) in str(err.value)


def test_missing_key_file_is_input_error(tmp_path):
    with pytest.raises(InputError, match="cannot read"):
        load_signing_key(tmp_path / "nope")


@pytest.fixture
def keyed_sitl():
    port = free_udp_port()
    s = Sitl(load_mission("li2022-urban"), listen=f"udpin:127.0.0.1:{port}", speedup=20,
             signing_key=KEY_A, server_policy=ServerPolicy(item_timeout_s=0.03)).start()
    s.port = port
    yield s
    s.stop()


def test_unsigned_upload_to_keyed_sitl_is_refused(keyed_sitl):
    m = flight_mission(keyed_sitl.scenario)
    with Link(f"udpout:127.0.0.1:{keyed_sitl.port}") as link:
        with pytest.raises(LinkError, match="never requested an item.*--signing-key"):
            upload_mission(link, m, policy=FAST)
    assert keyed_sitl.server.lists[0] == ()
    assert keyed_sitl.link.bad_data_count > 0          # it saw our messages and dropped them


def test_signed_upload_succeeds(keyed_sitl):
    m = flight_mission(keyed_sitl.scenario)
    with Link(f"udpout:127.0.0.1:{keyed_sitl.port}", signing_key=KEY_A) as link:
        rep = upload_mission(link, m, policy=FAST)
    assert rep.transfers[0].verified
    assert len(keyed_sitl.server.lists[0]) == len(m.items) + 1


def test_wrong_key_fails_cleanly(keyed_sitl):
    with Link(f"udpout:127.0.0.1:{keyed_sitl.port}", signing_key=KEY_B) as link:
        with pytest.raises(LinkError, match="signature check"):
            upload_mission(link, flight_mission(keyed_sitl.scenario), policy=FAST, heartbeat_timeout_s=1.5)
    assert keyed_sitl.server.lists[0] == ()


def test_cli_signed_and_unsigned(tmp_path, keyed_sitl):
    import json
    mpath = tmp_path / "m.json"
    mpath.write_text(json.dumps(flight_mission(keyed_sitl.scenario).to_dict()))
    key = tmp_path / "key.hex"
    key.write_text(KEY_A.hex() + "\n")
    url = f"udpout:127.0.0.1:{keyed_sitl.port}"
    res = CliRunner().invoke(main, ["upload", str(mpath), "--connect", url, "--signing-key", str(key),
                                    "--no-progress"])
    assert res.exit_code == 0, res.output
    bad = tmp_path / "bad.key"
    bad.write_text("ab" * 20)
    res = CliRunner().invoke(main, ["upload", str(mpath), "--connect", url, "--signing-key", str(bad)])
    assert res.exit_code == 2 and "40 characters" in res.output

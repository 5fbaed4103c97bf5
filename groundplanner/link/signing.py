"""MAVLink 2 message signing: the key file format and the pymavlink set-up.

A key file holds ONE line, either

* exactly 64 hexadecimal characters: the 32-byte secret key itself, or
* a passphrase (printable text, no 64-hex look-alike): the secret is SHA-256(passphrase as UTF-8),
  which is how MAVProxy's ``signing setup PASSPHRASE`` derives it, so the same passphrase gives
  the same key in MAVProxy and here.

Anything else is refused with an InputError naming the file: an empty file, more than one
non-empty line, bytes that are not UTF-8 text, control characters, or a run of hex digits of the
wrong length (32..128 hex characters other than 64 — almost certainly a mangled key, not a
passphrase). Leading/trailing whitespace and the final newline are ignored.
"""

from __future__ import annotations

import hashlib
import os
import re
import sys
from pathlib import Path

from ..errors import InputError

SECRET_KEY_BYTES = 32
_HEX = re.compile(r"[0-9a-fA-F]+")


def parse_signing_key(text: str, *, where: str = "signing key") -> bytes:
    """Return the 32-byte secret for the key-file text ``text`` (see module docstring)."""
    if any((ord(c) < 32 and c not in "\r\n\t") or ord(c) == 127 for c in text):
        raise InputError("signing key contains control characters (a raw binary key is not "
                         "accepted; write the 32 bytes as 64 hex characters)", where=where)
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    if not lines:
        raise InputError("empty signing key file: put 64 hex characters or a passphrase on one line",
                         where=where)
    if len(lines) > 1:
        raise InputError(f"signing key file has {len(lines)} non-empty lines, expected one "
                         "(64 hex characters or a passphrase)", where=where)
    line = lines[0]
    if _HEX.fullmatch(line):
        if len(line) == 2 * SECRET_KEY_BYTES:
            return bytes.fromhex(line)
        if 32 <= len(line) <= 128:
            raise InputError(f"signing key looks like hex but has {len(line)} characters; "
                             f"a key is exactly {2 * SECRET_KEY_BYTES} hex characters (32 bytes)",
                             where=where)
    return hashlib.sha256(line.encode("utf-8")).digest()


def load_signing_key(path: str | os.PathLike) -> bytes:
    """Read a key file (module docstring) and return the 32-byte secret; InputError if unusable."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as err:
        raise InputError(f"cannot read signing key file: {err.strerror}", where=str(p)) from err
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise InputError("signing key file is not UTF-8 text (a raw binary key is not accepted; "
                         "write it as 64 hex characters)", where=str(p)) from err
    return parse_signing_key(text, where=str(p))


def key_to_hex(secret: bytes) -> str:
    return secret.hex()


def enable_signing(mavfile, secret: bytes, *, link_id: int = 0, accept_unsigned: bool = False) -> None:
    """Sign everything ``mavfile`` sends and (unless ``accept_unsigned``) drop every incoming
    message that is unsigned or signed with another key. pymavlink turns a rejected packet into a
    BAD_DATA message and counts wrong signatures in ``mavfile.mav.signing.badsig_count``."""
    if len(secret) != SECRET_KEY_BYTES:
        raise InputError(f"signing secret must be {SECRET_KEY_BYTES} bytes, got {len(secret)}")
    dialect = sys.modules.get(type(mavfile.mav).__module__)
    if getattr(dialect, "WIRE_PROTOCOL_VERSION", "1.0") != "2.0":
        raise InputError("message signing needs MAVLink 2")
    allow = (lambda _mav, _msgid: True) if accept_unsigned else None
    mavfile.setup_signing(secret, sign_outgoing=True, allow_unsigned_callback=allow, link_id=link_id)

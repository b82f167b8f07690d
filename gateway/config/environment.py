"""The defaults systemd's environment gives (state directory, signing key credential)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

KEY_CREDENTIAL = "mavlink.key"
"""The signing key's credential name (the unit's ``LoadCredential=mavlink.key:…``)."""


def environment_defaults(environ: Mapping[str, str]) -> dict[str, dict[str, str]]:
    """The defaults systemd's environment gives (``systemd.exec(5)``): ``state.dir`` from
    ``$STATE_DIRECTORY`` (its first entry), ``mavlink.key_file`` from the credential
    ``mavlink.key`` in ``$CREDENTIALS_DIRECTORY``. A file or ``--set`` still wins."""
    defaults: dict[str, dict[str, str]] = {}
    state = environ.get("STATE_DIRECTORY", "").split(":")[0]
    if state:
        defaults["state"] = {"dir": state}
    credentials = environ.get("CREDENTIALS_DIRECTORY", "")
    if credentials and (Path(credentials) / KEY_CREDENTIAL).exists():
        defaults["mavlink"] = {"key_file": str(Path(credentials) / KEY_CREDENTIAL)}
    return defaults

"""Zenoh authentication and access control as shipped (docs/security.md), on real zenoh
sessions over loopback: the pilot's own configuration ``scripts/zenoh-acl.json5`` (the
pilot is the hub: the camera and the ground connect to it) and the fleet router's
``scripts/zenoh-acl-router.json5`` (every session is a client of the router).

Every rogue here is a real session that tries to publish: one with valid credentials of
another role (a ground station forging frames or telemetry, a camera forging telemetry),
one with a wrong password and one with none. The files are the shipped ones, with only
the path of the password dictionary pointed at a temporary copy. A control test runs the
same router with access control switched off and sees the forged telemetry arrive, so the
denials are the access control's doing and not the topology's.
"""

from __future__ import annotations

import contextlib
import json
import queue
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import pytest
import zenoh

from gateway.config import ConfigError, ZenohSection, load_config
from gateway.zenoh_link import ZenohLink, rover_key
from vcan_sim.harness.rig import free_tcp_port

SCRIPTS = Path(__file__).resolve().parents[2] / "scripts"
ROVER = "rocky7"
HUB_DICTIONARY = "/etc/morca/zenoh-users.txt"
ROUTER_DICTIONARY = "/etc/zenoh/morca-users.txt"
Publish = Callable[[int], None]


@dataclass(frozen=True)
class Secrets:
    """Temporary copies of the shipped files, each pointing at a temporary dictionary."""

    folder: Path
    dictionary: Path

    def shipped(self, name: str, dictionary_in_file: str) -> Path:
        """``scripts/<name>`` with its dictionary path replaced by the temporary one."""
        text = (SCRIPTS / name).read_text()
        assert dictionary_in_file in text, f"{name} no longer names {dictionary_in_file}"
        path = self.folder / name
        path.write_text(text.replace(dictionary_in_file, str(self.dictionary)))
        return path

    def peer(self, user: str, *, password: str | None = None) -> str:
        """The shipped peer example with ``user`` and its example password (or another)."""
        text = (SCRIPTS / "zenoh-acl-peer.example.json5").read_text()
        assert '"camera"' in text
        assert '"CHANGE-ME-camera"' in text
        text = text.replace('"CHANGE-ME-camera"', json.dumps(password or f"CHANGE-ME-{user}"))
        path = self.folder / f"peer-{user}-{password or 'example'}.json5"
        path.write_text(text.replace('"camera"', json.dumps(user)))
        path.chmod(0o600)
        return str(path)


@pytest.fixture
def secrets(tmp_path: Path) -> Secrets:
    dictionary = tmp_path / "users.txt"
    dictionary.write_text((SCRIPTS / "zenoh-acl-users.example").read_text())
    dictionary.chmod(0o600)
    return Secrets(tmp_path, dictionary)


class Links:
    """Opens ZenohLinks for a test and closes them all, newest first."""

    def __init__(self) -> None:
        self._links: list[ZenohLink] = []

    def open(self, section: ZenohSection) -> ZenohLink:
        link = ZenohLink.open(section, ROVER)
        self._links.append(link)
        return link

    def close(self) -> None:
        while self._links:
            self._links.pop().close()


@pytest.fixture
def links() -> Iterator[Links]:
    opened = Links()
    yield opened
    opened.close()


def drain(inbox: queue.Queue[bytes], into: list[bytes], wait_s: float) -> None:
    try:
        into.append(inbox.get(timeout=wait_s))
        while True:
            into.append(inbox.get_nowait())
    except queue.Empty:
        pass


def race(
    *,
    authorised: tuple[bytes, Publish],
    rogues: Sequence[Publish],
    inbox: queue.Queue[bytes],
    timeout_s: float = 20.0,
) -> list[bytes]:
    """Everything the subscriber got while the rogues and the authorised publisher put.

    Both put each round until five authorised messages arrived (discovery is done); then
    every rogue puts twenty more, and the authorised publisher goes on until five of its
    messages sent after that burst arrived, so a rogue message that was going to be let
    through has had its chance. ``authorised`` is (its payload prefix, its put).
    """
    prefix, put = authorised
    received: list[bytes] = []
    deadline = time.monotonic() + timeout_s

    def authorised_after(n0: int) -> int:
        return sum(1 for m in received if m.startswith(prefix) and int(m.split(b":")[1]) >= n0)

    n = 0
    while authorised_after(0) < 5:
        assert time.monotonic() < deadline, f"no {prefix!r} messages arrived: {received[:5]}"
        for rogue in rogues:
            rogue(n)
        put(n)
        n += 1
        drain(inbox, received, 0.05)
    for k in range(20):
        for rogue in rogues:
            rogue(10_000 + k)
    after = n
    while authorised_after(after) < 5:
        assert time.monotonic() < deadline, "the authorised publisher stopped arriving"
        put(n)
        n += 1
        drain(inbox, received, 0.05)
    return received


def wait_for(inbox: queue.Queue[bytes], prefix: bytes, put: Publish, timeout_s: float) -> None:
    """Put until a message starting with ``prefix`` arrives (fails after ``timeout_s``)."""
    received: list[bytes] = []
    deadline = time.monotonic() + timeout_s
    n = 0
    while not any(m.startswith(prefix) for m in received):
        assert time.monotonic() < deadline, f"no {prefix!r} message arrived"
        put(n)
        n += 1
        drain(inbox, received, 0.05)


def frames(link: ZenohLink, name: str) -> Publish:
    return lambda n: link.publish_bytes("stereo", f"{name}:{n}".encode())


def telemetry(link: ZenohLink, name: str) -> Publish:
    return lambda n: link.publish_json("telemetry/pose", {"from": name, "n": n})


def tagged(into: queue.Queue[bytes]) -> Callable[[bytes], None]:
    """A telemetry subscriber callback queueing ``<from>:<n>`` like the frames' payloads."""

    def handler(payload: bytes) -> None:
        message = json.loads(payload)
        into.put(f"{message['from']}:{message['n']}".encode())

    return handler


# ---- the pilot as the hub: scripts/zenoh-acl.json5 ----------------------------------------


@pytest.fixture
def hub(secrets: Secrets, links: Links) -> tuple[str, ZenohLink]:
    """The pilot's link on the shipped configuration, listening on a free port."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    config = secrets.shipped("zenoh-acl.json5", HUB_DICTIONARY)
    pilot = links.open(ZenohSection(listen=(endpoint,), config_file=str(config)))
    return endpoint, pilot


def test_hub_pilot_takes_stereo_frames_only_from_the_camera(
    hub: tuple[str, ZenohLink], secrets: Secrets, links: Links
) -> None:
    endpoint, pilot = hub
    inbox: queue.Queue[bytes] = queue.Queue()
    pilot.subscribe("stereo", inbox.put)

    def peer(config_file: str = "") -> ZenohLink:
        return links.open(ZenohSection(listen=(), connect=(endpoint,), config_file=config_file))

    ground = peer(secrets.peer("ground"))
    wrong_password = peer(secrets.peer("camera", password="guessed"))
    anonymous = peer()
    camera = peer(secrets.peer("camera"))
    got = race(
        authorised=(b"camera:", frames(camera, "camera")),
        rogues=[
            frames(ground, "ground"),
            frames(wrong_password, "wrong"),
            frames(anonymous, "anon"),
        ],
        inbox=inbox,
    )
    assert all(m.startswith(b"camera:") for m in got), got


def test_hub_pilot_sends_telemetry_to_the_ground_only(
    hub: tuple[str, ZenohLink], secrets: Secrets, links: Links
) -> None:
    endpoint, pilot = hub
    to_ground: queue.Queue[bytes] = queue.Queue()
    to_camera: queue.Queue[bytes] = queue.Queue()
    camera = links.open(
        ZenohSection(listen=(), connect=(endpoint,), config_file=secrets.peer("camera"))
    )
    camera.subscribe("telemetry/pose", tagged(to_camera))
    ground = links.open(
        ZenohSection(listen=(), connect=(endpoint,), config_file=secrets.peer("ground"))
    )
    ground.subscribe("telemetry/pose", tagged(to_ground))
    got = race(authorised=(b"pilot:", telemetry(pilot, "pilot")), rogues=[], inbox=to_ground)
    assert all(m.startswith(b"pilot:") for m in got)
    assert to_camera.empty(), "the camera received telemetry it is not allowed"


def test_hub_pilot_answers_status_queries_of_the_ground(
    hub: tuple[str, ZenohLink], secrets: Secrets, links: Links
) -> None:
    endpoint, pilot = hub
    pilot.declare_status(lambda: {"mode": "HOLD"})
    section = ZenohSection(listen=(), connect=(endpoint,), config_file=secrets.peer("ground"))
    answers: list[bytes] = []
    deadline = time.monotonic() + 10.0
    with ZenohLink.open(section, ROVER) as ground:
        session = ground._session  # the link has no query API; the session is the real one
        while not answers and time.monotonic() < deadline:
            answers = [
                r.ok.payload.to_bytes()
                for r in session.get(rover_key(ROVER, "status"), timeout=0.5)
                if r.ok is not None
            ]
    assert [json.loads(a) for a in answers] == [{"mode": "HOLD"}]


def test_hub_pilot_takes_localize_queries_from_the_ground(
    hub: tuple[str, ZenohLink], secrets: Secrets, links: Links
) -> None:
    """The restart hold's zenoh query (``docs/deployment.md``): allowed for ``ground``."""
    endpoint, pilot = hub
    pilot.declare_request("localize", lambda payload: {"accepted": payload == b'{"confirm": true}'})
    section = ZenohSection(listen=(), connect=(endpoint,), config_file=secrets.peer("ground"))
    answers: list[bytes] = []
    deadline = time.monotonic() + 10.0
    with ZenohLink.open(section, ROVER) as ground:
        session = ground._session  # the link has no query API; the session is the real one
        while not answers and time.monotonic() < deadline:
            answers = [
                r.ok.payload.to_bytes()
                for r in session.get(
                    rover_key(ROVER, "localize"), payload='{"confirm": true}', timeout=0.5
                )
                if r.ok is not None
            ]
    assert [json.loads(a) for a in answers] == [{"accepted": True}]


def test_the_telemetry_tool_reads_the_hub_with_ground_credentials(
    hub: tuple[str, ZenohLink], secrets: Secrets, tmp_path: Path
) -> None:
    """``morca telemetry --zenoh-config`` (a real process) authenticates as ``ground``."""
    endpoint, pilot = hub
    record = tmp_path / "telemetry.jsonl"
    command = [sys.executable, "-m", "gateway.cli", "telemetry", "--connect", endpoint]
    command += ["--zenoh-config", secrets.peer("ground"), "--count", "1", "--record", str(record)]
    tool = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        n = 0
        deadline = time.monotonic() + 30.0
        while tool.poll() is None:
            assert time.monotonic() < deadline, "morca telemetry received nothing"
            telemetry(pilot, "pilot")(n)
            n += 1
            with contextlib.suppress(subprocess.TimeoutExpired):
                tool.wait(timeout=0.05)
    finally:
        if tool.poll() is None:
            tool.kill()
        _, stderr = tool.communicate(timeout=10.0)
    assert tool.returncode == 0, stderr.decode()
    (line,) = record.read_text().splitlines()
    assert json.loads(line)["message"]["from"] == "pilot"


@pytest.mark.parametrize("tool", ["telemetry", "sim"])
def test_the_tools_refuse_an_unreadable_zenoh_config_with_a_clear_error(
    tool: str, tmp_path: Path
) -> None:
    missing = tmp_path / "missing.json5"
    command = [sys.executable, "-m", "gateway.cli", tool, "--zenoh-config", str(missing)]
    if tool == "sim":
        command += ["--scenario", "fig11", "--can", "virtual:acl-test", "--duration-s", "1"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120.0, check=False)
    assert done.returncode == 2
    assert f"--zenoh-config: cannot read zenoh configuration '{missing}'" in done.stderr


# ---- the fleet router: scripts/zenoh-acl-router.json5 -------------------------------------


@dataclass
class Fleet:
    endpoint: str
    links: Links
    secrets: Secrets

    def client(self, user: str) -> ZenohLink:
        section = ZenohSection(
            mode="client",
            listen=(),
            connect=(self.endpoint,),
            config_file=self.secrets.peer(user),
        )
        return self.links.open(section)


def open_router(secrets: Secrets, *, access_control: bool) -> tuple[zenoh.Session, str]:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    conf = zenoh.Config.from_file(str(secrets.shipped("zenoh-acl-router.json5", ROUTER_DICTIONARY)))
    conf.insert_json5("listen/endpoints", json.dumps([endpoint]))
    conf.insert_json5("access_control/enabled", json.dumps(access_control))
    return zenoh.open(conf), endpoint


@pytest.fixture(params=[True], ids=["acl"])
def fleet(request: pytest.FixtureRequest, secrets: Secrets, links: Links) -> Iterator[Fleet]:
    router, endpoint = open_router(secrets, access_control=request.param)
    try:
        yield Fleet(endpoint, links, secrets)
        links.close()
    finally:
        router.close()


def test_router_passes_telemetry_only_from_the_pilot(fleet: Fleet) -> None:
    inbox: queue.Queue[bytes] = queue.Queue()
    fleet.client("ground").subscribe("telemetry/pose", tagged(inbox))
    forger = fleet.client("ground")
    camera = fleet.client("camera")
    pilot = fleet.client("pilot")
    got = race(
        authorised=(b"pilot:", telemetry(pilot, "pilot")),
        rogues=[telemetry(forger, "ground"), telemetry(camera, "camera")],
        inbox=inbox,
    )
    assert all(m.startswith(b"pilot:") for m in got), got


def test_router_passes_stereo_frames_only_from_the_camera(fleet: Fleet) -> None:
    inbox: queue.Queue[bytes] = queue.Queue()
    fleet.client("pilot").subscribe("stereo", inbox.put)
    forger = fleet.client("ground")
    camera = fleet.client("camera")
    got = race(
        authorised=(b"camera:", frames(camera, "camera")),
        rogues=[frames(forger, "ground")],
        inbox=inbox,
    )
    assert all(m.startswith(b"camera:") for m in got), got


@pytest.mark.parametrize("fleet", [False], ids=["no-acl"], indirect=True)
def test_control_without_access_control_forged_telemetry_arrives(fleet: Fleet) -> None:
    """The same router and clients with ``access_control.enabled = false``: the forger's
    telemetry reaches the ground, so the test above fails if the rules stop denying it."""
    inbox: queue.Queue[bytes] = queue.Queue()
    fleet.client("ground").subscribe("telemetry/pose", tagged(inbox))
    forger = fleet.client("ground")
    wait_for(inbox, b"ground:", telemetry(forger, "ground"), timeout_s=20.0)


# ---- [zenoh] config_file validation ----------------------------------------------------------


def problems(config_file: Path) -> list[str]:
    with pytest.raises(ConfigError) as raised:
        load_config(None, overrides=[f'zenoh.config_file="{config_file}"', 'mavlink.signing="off"'])
    return raised.value.problems


def test_config_file_the_shipped_one_validates(secrets: Secrets) -> None:
    config_file = secrets.shipped("zenoh-acl.json5", HUB_DICTIONARY)
    config = load_config(
        None, overrides=[f'zenoh.config_file="{config_file}"', 'mavlink.signing="off"']
    )
    assert config.zenoh.config_file == str(config_file)


def test_config_file_missing(tmp_path: Path) -> None:
    missing = tmp_path / "none.json5"
    assert problems(missing) == [
        f"zenoh.config_file: cannot read zenoh configuration '{missing}': No such file or directory"
    ]


def test_config_file_not_zenoh(tmp_path: Path) -> None:
    path = tmp_path / "bad.json5"
    path.write_text('{ mode: "rover" }')
    (problem,) = problems(path)
    assert problem.startswith(f"zenoh.config_file: '{path}' is not a valid zenoh configuration:")
    assert "rover" in problem
    assert ".rs:" not in problem  # zenoh's Rust source locations are stripped


def test_config_file_dictionary_missing(secrets: Secrets) -> None:
    config_file = secrets.shipped("zenoh-acl.json5", HUB_DICTIONARY)
    secrets.dictionary.unlink()
    assert problems(config_file) == [
        f"zenoh.config_file: zenoh password dictionary '{secrets.dictionary}': "
        "No such file or directory"
    ]


def test_config_file_dictionary_readable_by_others(secrets: Secrets) -> None:
    config_file = secrets.shipped("zenoh-acl.json5", HUB_DICTIONARY)
    secrets.dictionary.chmod(0o644)
    (problem,) = problems(config_file)
    assert problem.endswith(
        "has mode 0644; it holds passwords and must not be accessible by "
        "group or others (chmod 600)"
    )


def test_config_file_with_a_password_readable_by_others(secrets: Secrets) -> None:
    peer = Path(secrets.peer("pilot"))
    peer.chmod(0o640)
    (problem,) = problems(peer)
    assert problem.startswith(f"zenoh.config_file: zenoh configuration '{peer}' has mode 0640")


def test_config_file_access_control_zenoh_refuses(tmp_path: Path) -> None:
    """Valid JSON5 and fields, but an access-control block zenoh refuses only when a
    session opens (rules without subjects and policies): reported at validation."""
    path = tmp_path / "acl.json5"
    path.write_text(
        '{ access_control: { enabled: true, default_permission: "deny", rules: '
        '[{ id: "r", permission: "allow", messages: ["put"], key_exprs: ["rover/**"] }] } }'
    )
    (problem,) = problems(path)
    assert problem.startswith(f"zenoh.config_file: zenoh refuses '{path}':")
    assert "rules/subjects/policies" in problem

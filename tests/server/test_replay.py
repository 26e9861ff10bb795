"""The 3D replay: scenes per task, body poses from qpos, playback, per-client state, binding.

Every viser server here listens on 127.0.0.1 with a free port and is stopped by its fixture
or context manager. Clients are real websocket connections that speak viser's protocol as far
as it takes to count as connected (one camera message).
"""

from __future__ import annotations

import contextlib
import logging
import socket
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import msgspec
import mujoco
import numpy as np
import pytest
import viser
import viser.transforms as vtf
from viser import _messages
from websockets.sync.client import ClientConnection, connect

from server.replay import (
    AssetCache,
    CurveAsset,
    MujocoAsset,
    Playback,
    ReplayItem,
    ReplayServer,
    ReplaySession,
    load_asset,
)
from server.replay.geoms import capsule_mesh
from server.replay.playback import parse_candidate_ids
from server.replay.server import parse_path
from trainer.tasks import mountaincar

ROOT = Path(__file__).resolve().parents[2]
REACHER_XML = ROOT / "trainer" / "tasks" / "assets" / "reacher_two_targets.xml"


def wait_for(predicate: Callable[[], bool], timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.02)
    return predicate()


@pytest.fixture(scope="module")
def assets() -> AssetCache:
    return AssetCache()


@pytest.fixture
def viser_server() -> Iterator[viser.ViserServer]:
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        yield server
    finally:
        server.stop()


def random_qpos(model: mujoco.MjModel, rows: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    qpos = np.tile(model.qpos0, (rows, 1))
    qpos += rng.normal(0.0, 0.5, size=qpos.shape)
    return qpos


@pytest.mark.parametrize("name", ["reacher-two-targets", "HalfCheetah-v5"])
def test_mujoco_body_poses_match_mj_forward(
    name: str, assets: AssetCache, viser_server: viser.ViserServer
) -> None:
    asset = assets.get(name)
    assert isinstance(asset, MujocoAsset)
    model = asset.model
    moving = {g.body_id for g in asset.geoms if g.body_id != 0}
    assert moving, "the model has bodies with visible geoms"
    qpos = random_qpos(model, rows=6)
    copy = asset.copy(viser_server.scene, "/t", qpos, offset=np.zeros(3), ghost=False, static=True)
    assert set(copy.bodies) == moving
    data = mujoco.MjData(model)
    for step in (0, 3, 5):
        copy.show(step)
        data.qpos[:] = qpos[step]
        mujoco.mj_forward(model, data)
        for body, handle in copy.bodies.items():
            np.testing.assert_allclose(handle.position, data.xpos[body], atol=1e-9)
            np.testing.assert_allclose(handle.wxyz, data.xquat[body], atol=1e-9)
    copy.show(100)  # past the end: the last row
    data.qpos[:] = qpos[-1]
    mujoco.mj_forward(model, data)
    body = next(iter(copy.bodies))
    np.testing.assert_allclose(copy.bodies[body].position, data.xpos[body], atol=1e-9)
    copy.remove()


def test_reacher_scene_has_every_geom_with_its_colour(assets: AssetCache) -> None:
    asset = assets.get("reacher-two-targets")
    assert isinstance(asset, MujocoAsset)
    model = mujoco.MjModel.from_xml_path(str(REACHER_XML))
    assert len(asset.geoms) == model.ngeom == 12
    by_name = {
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g.geom_id): g for g in asset.geoms
    }
    assert by_name["target_a"].kind == "sphere"
    assert np.allclose(by_name["target_a"].rgb255, (229.5, 51, 51), atol=0.5)
    assert by_name["link0"].kind == "capsule" and by_name["link0"].vertices is not None
    assert by_name["root"].kind == "cylinder"
    assert by_name["ground"].kind == "plane"
    assert by_name["midpoint"].opacity == pytest.approx(0.6)


def test_halfcheetah_scene(assets: AssetCache, viser_server: viser.ViserServer) -> None:
    asset = assets.get("HalfCheetah-v5")
    assert isinstance(asset, MujocoAsset)
    kinds = {g.kind for g in asset.geoms}
    assert kinds == {"plane", "capsule"}
    assert asset.model.nq == 9
    qpos = random_qpos(asset.model, rows=3)
    copy = asset.copy(viser_server.scene, "/hc", qpos, offset=np.zeros(3), ghost=True, static=True)
    assert copy.rows == 3 and copy.ghost


MESH_XML = """
<mujoco>
  <asset>
    <mesh name="tet" vertex="0 0 0  1 0 0  0 1 0  0 0 1"/>
    <material name="green" rgba="0 1 0 1"/>
  </asset>
  <worldbody>
    <body name="b" pos="0 0 1">
      <freejoint/>
      <geom type="mesh" mesh="tet" material="green"/>
      <geom type="ellipsoid" size="0.1 0.2 0.3" rgba="1 0 0 1"/>
      <geom type="box" size="0.1 0.2 0.3" group="3"/>
    </body>
  </worldbody>
</mujoco>
"""


def test_mesh_geoms_carry_triangles_and_material_colour(viser_server: viser.ViserServer) -> None:
    model = mujoco.MjModel.from_xml_string(MESH_XML)
    asset = MujocoAsset.from_model(model)
    kinds = [g.kind for g in asset.geoms]
    assert kinds == ["mesh", "ellipsoid"]  # group 3 (collision) is not drawn
    mesh = asset.geoms[0]
    assert mesh.vertices is not None and mesh.faces is not None
    assert mesh.faces.shape == (4, 3) and mesh.faces.max() < len(mesh.vertices)
    assert mesh.rgb255 == (0, 255, 0)
    copy = asset.copy(
        viser_server.scene,
        "/m",
        random_qpos(model, 2),
        offset=np.zeros(3),
        ghost=False,
        static=True,
    )
    assert set(copy.bodies) == {1}


def test_capsule_mesh_is_closed_and_outward() -> None:
    vertices, faces = capsule_mesh(0.1, 0.5)
    assert vertices[:, 2].min() == pytest.approx(-0.6) and vertices[:, 2].max() == pytest.approx(
        0.6
    )
    tri = vertices[faces].astype(np.float64)
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    proper = np.linalg.norm(normals, axis=1) > 1e-12
    outward = np.einsum("ij,ij->i", normals, tri.mean(axis=1))[proper]
    assert np.all(outward > 0)


def test_mountaincar_car_rides_the_landscape(viser_server: viser.ViserServer) -> None:
    asset = load_asset("mountaincar-two-peaks")
    assert isinstance(asset, CurveAsset)
    xs = np.array([[-1.0], [-0.3], [0.0], [0.7], [5.0]])  # the last one is clipped to X_MAX
    copy = asset.copy(viser_server.scene, "/mc", xs, offset=np.zeros(3), ghost=False, static=True)
    for step, x in enumerate(np.clip(xs[:, 0], -mountaincar.X_MAX, mountaincar.X_MAX)):
        copy.show(step)
        np.testing.assert_allclose(copy.car.position, [x, 0.0, mountaincar.height(x)], atol=1e-9)
        slope = (mountaincar.height(x + 1e-6) - mountaincar.height(x - 1e-6)) / 2e-6
        forward = vtf.SO3(np.asarray(copy.car.wxyz)).apply(np.array([1.0, 0.0, 0.0]))
        np.testing.assert_allclose(
            forward, np.array([1.0, 0.0, slope]) / np.hypot(1, slope), atol=1e-5
        )
    vertices, faces = asset.landscape()
    np.testing.assert_allclose(vertices[:, 2], mountaincar.height(vertices[:, 0]), atol=1e-6)
    assert faces.max() < len(vertices)


def test_playback_clock() -> None:
    clock = Playback(rows=11, dt=0.1)
    assert not clock.advance(1.0)  # paused
    clock.playing = True
    assert clock.advance(0.25) and clock.step == 2  # 0.05 s carried over
    assert clock.advance(0.05) and clock.step == 3
    clock.speed = 2.0
    assert clock.advance(0.2) and clock.step == 7
    assert clock.advance(0.5) and clock.step == 6  # 7 + 10 = 17 wraps to 6 of 0..10
    clock.loop = False
    assert clock.seek(99) and clock.step == 10
    assert not clock.advance(1.0) and clock.step == 10 and not clock.playing


def test_parse_candidate_ids() -> None:
    assert parse_candidate_ids("12") == (12,)
    assert parse_candidate_ids(" 12, 15 ") == (12, 15)
    assert parse_candidate_ids("/candidates/3,4/") == (3, 4)
    for bad in ("", "a", "1,-2", "/candidates/"):
        with pytest.raises(ValueError):
            parse_candidate_ids(bad)


def test_replay_item_checks_shapes() -> None:
    with pytest.raises(ValueError):
        ReplayItem("reacher-two-targets", np.zeros((5, 2)), dt=0.02, learned_costs=np.zeros(5))
    with pytest.raises(ValueError):
        ReplayItem("reacher-two-targets", np.zeros(5), dt=0.02)
    item = ReplayItem(
        "reacher-two-targets", np.zeros((5, 2)), dt=0.02, learned_costs=np.arange(4.0)
    )
    assert item.cost_at(2) == (2.0, 3.0) and item.cost_at(4) is None


ARRAYS: dict[int, np.ndarray] = {i: np.random.default_rng(i).normal(size=(21, 2)) for i in range(6)}


def load_reacher(candidate_id: int) -> ReplayItem:
    if candidate_id not in ARRAYS:
        raise KeyError(candidate_id)
    costs = np.arange(20, dtype=np.float64) + candidate_id / 10
    return ReplayItem(
        "reacher-two-targets",
        ARRAYS[candidate_id],
        dt=0.02,
        learned_costs=costs,
        label=f"c{candidate_id}",
    )


def test_session_costs_layout_and_errors(
    assets: AssetCache, viser_server: viser.ViserServer
) -> None:
    session = ReplaySession(
        viser_server.scene, viser_server.gui, load_candidate=load_reacher, assets=assets
    )
    assert session.load([1, 2])
    assert session.candidate_ids == (1, 2)
    spacing = assets.get("reacher-two-targets").spacing
    np.testing.assert_allclose([c.offset[1] for c in session.copies], [0.0, spacing])
    session.seek(3)
    assert session.step == 3
    assert f"{3.1:.3f}" in session.cost_text and f"{3.2:.3f}" in session.cost_text
    assert f"{0.1 + 1.1 + 2.1 + 3.1:.3f}" in session.cost_text  # running sum
    session.set_layout("ghosts")
    assert [c.ghost for c in session.copies] == [False, True]
    assert all(not np.any(c.offset) for c in session.copies)
    assert session.step == 3  # a new layout keeps the time
    assert not session.load([1, 99])  # unknown id: the old candidates stay
    assert session.candidate_ids == (1, 2)
    session.close()
    assert session.copies == []


def fake_client(port: int, path: str = "/") -> ClientConnection:
    """A websocket that viser counts as a client once it has sent a camera message."""
    conn = connect(f"ws://127.0.0.1:{port}{path}", subprotocols=[f"viser-v{viser.__version__}"])
    camera = _messages.ViewerCameraMessage(
        wxyz=(1.0, 0.0, 0.0, 0.0), position=(0.0, -1.0, 1.0), fov=1.0, near=0.01, far=100.0,
        image_height=240, image_width=320, look_at=(0.0, 0.0, 0.0), up_direction=(0.0, 0.0, 1.0),
    )  # fmt: skip
    conn.send(msgspec.msgpack.encode(camera.as_serializable_dict()))
    return conn


def listening_addresses(port: int) -> set[str]:
    """Local addresses with a TCP socket listening on ``port`` (Linux /proc)."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with contextlib.suppress(FileNotFoundError), open(table) as f:
            for line in f.readlines()[1:]:
                local, state = line.split()[1], line.split()[3]
                address, hex_port = local.rsplit(":", 1)
                if state == "0A" and int(hex_port, 16) == port:
                    found.add(address)
    return found


def test_server_binds_loopback_and_stops(caplog: pytest.LogCaptureFixture) -> None:
    replay = ReplayServer(port=0, load_candidate=load_reacher)
    assert replay.host == "127.0.0.1"
    with replay:
        port = replay.port
        if Path("/proc/net/tcp").exists():
            assert listening_addresses(port) == {"0100007F"}  # 127.0.0.1, nothing else
        assert replay.url_for([1, 2]).endswith(f"ws://127.0.0.1:{port}/candidates/1,2")
        assert replay.url_for([1, 2], grant="abc").endswith(
            f"ws://127.0.0.1:{port}/g/abc/candidates/1,2"
        )
        caplog.set_level(logging.WARNING, logger="server.replay.server")
        with fake_client(port) as client:
            client.send(msgspec.msgpack.encode(_messages.ShareUrlRequest().as_serializable_dict()))
            assert wait_for(lambda: "refused" in caplog.text)
        started = time.monotonic()
    assert time.monotonic() - started < 10.0
    with pytest.raises(OSError), socket.create_connection(("127.0.0.1", port), timeout=1.0):
        pass


def test_two_clients_have_independent_replays(assets: AssetCache) -> None:
    replay = ReplayServer(port=0, load_candidate=load_reacher, tick_hz=100.0, assets=assets)
    everything = replay.grant(lambda _: True)
    with (
        replay,
        fake_client(replay.port, f"/g/{everything}/candidates/1,2") as a,
        fake_client(replay.port, f"/g/{everything}") as b,
    ):
        assert wait_for(lambda: len(replay.sessions()) == 2)
        assert wait_for(lambda: any(s.copies for s in replay.sessions().values()))
        by_ids = {s.candidate_ids: s for s in replay.sessions().values()}
        first, second = by_ids[(1, 2)], by_ids[()]
        assert second.load([3])
        first.set_playing(True)
        assert wait_for(lambda: first.step > 2)
        assert second.step == 0 and not second.playback.playing
        first.set_playing(False)
        paused_at = first.step
        second.seek(7)
        assert second.step == 7 and first.step == paused_at
        assert first.candidate_ids == (1, 2) and second.candidate_ids == (3,)
        assert len(first.copies) == 2 and len(second.copies) == 1
        a.close()
        assert wait_for(lambda: len(replay.sessions()) == 1)
        assert next(iter(replay.sessions().values())) is second
        b.close()


def test_parse_path() -> None:
    assert parse_path("/g/tok/candidates/1,2") == ("tok", (1, 2))
    assert parse_path("/g/tok") == ("tok", ())
    assert parse_path("/candidates/3") == (None, (3,))
    assert parse_path("/g//candidates/3?x=1") == (None, (3,))
    assert parse_path("/candidates/x") == (None, ())
    assert parse_path("/") == (None, ())


def test_a_client_sees_only_what_its_grant_allows(assets: AssetCache) -> None:
    """No grant, a made-up grant, an expired grant: nothing loads. A grant for candidate 1
    shows 1, and refuses 2 in the GUI with the same words as an unknown id."""
    replay = ReplayServer(port=0, load_candidate=load_reacher, tick_hz=100.0, assets=assets)
    with replay:
        only_one = replay.grant(lambda cid: cid == 1)
        expired = replay.grant(lambda _: True, ttl_s=-1.0)
        paths = {
            "none": "/candidates/1",
            "made up": "/g/not-a-grant/candidates/1",
            "expired": f"/g/{expired}/candidates/1",
            "one": f"/g/{only_one}/candidates/1",
        }
        clients = {name: fake_client(replay.port, path) for name, path in paths.items()}
        try:
            assert wait_for(lambda: len(replay.sessions()) == 4)
            assert wait_for(lambda: sum(bool(s.items) for s in replay.sessions().values()) == 1)
            shown = [s for s in replay.sessions().values() if s.items]
            assert shown[0].candidate_ids == (1,)
            assert not shown[0].load([2])
            assert "no candidate 2 that this link may show" in shown[0]._status.content
            assert shown[0].candidate_ids == (1,)  # still showing 1
            for session in replay.sessions().values():
                if session is not shown[0]:
                    assert not session.load([1]) and not session.items
        finally:
            for client in clients.values():
                client.close()

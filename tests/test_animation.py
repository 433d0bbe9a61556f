"""Meshcat HTML export: content, equivalence with meshcat's server, kinematics, a real browser."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
import threading
from pathlib import Path

import numpy as np
import pytest
import umsgpack
from PIL import Image

from armfuzzy import InputError, RobotModel
from armfuzzy.animation import StaticSceneWindow, build_scene, export_html
from armfuzzy.experiment import run_scenario
from armfuzzy.scenarios import get_scenario

SHORT = get_scenario("pick-and-place").with_(duration=3.0)
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--window-size=800,600",
]


@pytest.fixture(scope="module")
def runs():
    return {c: run_scenario(c, SHORT) for c in ("smc", "afsmc")}


@pytest.fixture(scope="module")
def page(runs, tmp_path_factory):
    return export_html(runs, tmp_path_factory.mktemp("html") / "anim.html")


def _chromium() -> str:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.fail(
            "headless Chromium is required (Debian package 'chromium'; .ci/run installs it)"
        )
    return exe


def _screenshot(html: Path, png: Path, budget_ms: int, netlog: Path | None = None) -> np.ndarray:
    args = [
        _chromium(),
        *CHROMIUM_FLAGS,
        f"--user-data-dir={tempfile.mkdtemp()}",
        f"--virtual-time-budget={budget_ms}",
        f"--screenshot={png}",
    ]
    if netlog is not None:
        args.append(f"--log-net-log={netlog}")
    subprocess.run([*args, html.resolve().as_uri()], capture_output=True, timeout=180, check=True)
    return np.asarray(Image.open(png).convert("RGB"), dtype=float)


def _animation_tracks(window: StaticSceneWindow) -> dict[str, dict]:
    """Decode the set_animation command of a scene: {path: {"position": (F, 3), ...}}."""
    blob = window.tree.animation
    doc = umsgpack.unpackb(blob)
    out = {}
    for entry in doc["animations"]:
        tracks = {}
        for track in entry["clip"]["tracks"]:
            keys = sorted(track["keys"], key=lambda k: k["time"])
            tracks[track["name"].lstrip(".")] = np.array([k["value"] for k in keys], dtype=float)
        out[entry["path"].lstrip("/")] = tracks
    return out


def test_page_is_self_contained(page):
    html = page.read_text()
    assert "MeshCat.Viewer" in html and "handle_command_bytearray" in html
    # meshcat's viewer is embedded, not linked; the only fetches are data: URLs.
    assert "<script src=" not in html and "<link " not in html
    commands = html.split("var viewer = new MeshCat.Viewer", 1)[1]
    fetches = [line for line in commands.splitlines() if "fetch(" in line]
    assert len(fetches) > 10 and all(line.strip().startswith('fetch("data:') for line in fetches)
    assert page.stat().st_size < 5e6


def test_matches_meshcats_own_server_page(runs):
    """The in-process page equals what meshcat's ZMQ server returns for the same commands (its
    life-cycle managed here: started, used, and shut down with no process left)."""
    import meshcat

    replay = _recorded_commands({"afsmc": runs["afsmc"]})
    server_vis = meshcat.Visualizer()
    proc = server_vis.window.server_proc
    try:
        ours = StaticSceneWindow()
        for cmd in replay:  # the same commands into both windows
            server_vis.window.send(cmd)
            ours.send(cmd)
        served = server_vis.static_html()
    finally:
        proc.kill()
        proc.wait(timeout=10)
    assert proc.poll() is not None  # no server left behind
    assert len(replay) > 20
    assert " ".join(ours.get_scene().split()) == " ".join(served.split())


def _recorded_commands(runs):
    """The exact command sequence build_scene sends, captured by a recording window."""

    class Recorder(StaticSceneWindow):
        def __init__(self):
            super().__init__()
            self.commands = []

        def send(self, command):
            self.commands.append(command)
            super().send(command)

    import armfuzzy.animation as anim

    original = anim.StaticSceneWindow
    anim.StaticSceneWindow = Recorder
    try:
        window, _ = anim.build_scene(runs, RobotModel(), fps=10)
    finally:
        anim.StaticSceneWindow = original
    return window.commands


def test_animated_transforms_equal_forward_kinematics(runs):
    """Link-box centres in the animation = planar FK of the recorded q (closed form here)."""
    res = runs["afsmc"]
    window, built = build_scene({"afsmc": res}, RobotModel(), fps=30)
    tracks = _animation_tracks(window)
    frames = built["frames"]["afsmc"]
    assert np.all(np.diff(res.t[frames]) == pytest.approx(1 / 30, abs=1.01e-3))
    q = res.q[frames]
    angles = np.cumsum(q, axis=1)
    joints = np.concatenate(
        [
            np.zeros((len(q), 1, 2)),
            np.cumsum(np.stack([np.cos(angles), np.sin(angles)], -1), axis=1),
        ],
        1,
    )
    for i in range(3):
        centre = joints[:, i] + 0.5 * np.stack([np.cos(angles[:, i]), np.sin(angles[:, i])], -1)
        pos = tracks[f"meshcat/armfuzzy/afsmc/link{i + 1}_0"]["position"]
        # world (x, y, z) = planar (x, 0, y): the arm moves in the x-z plane.
        np.testing.assert_allclose(pos[:, 0], centre[:, 0], atol=1e-6)
        np.testing.assert_allclose(pos[:, 1], 0.0, atol=1e-6)
        np.testing.assert_allclose(pos[:, 2], centre[:, 1], atol=1e-6)


def test_export_in_parallel_leaves_no_process_or_partial_file(runs, tmp_path):
    before = set(os.listdir("/proc"))
    paths = [tmp_path / f"p{i}.html" for i in range(3)]
    threads = [threading.Thread(target=export_html, args=({"smc": runs["smc"]}, p)) for p in paths]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    texts = [p.read_text() for p in paths]
    assert texts[0] == texts[1] == texts[2]
    assert sorted(x.name for x in tmp_path.iterdir()) == ["p0.html", "p1.html", "p2.html"]
    children = [
        pid
        for pid in set(os.listdir("/proc")) - before
        if pid.isdigit()
        and Path(f"/proc/{pid}/stat").exists()
        and Path(f"/proc/{pid}/stat").read_text().split()[3] == str(os.getpid())
    ]
    assert children == []


def test_bad_input(runs, tmp_path):
    res = runs["smc"]
    empty = res.__class__(
        t=res.t[:1],
        q=res.q[:1],
        v=res.v[:1],
        tau=res.tau[:1],
        tau_d=res.tau_d[:1],
        signals={},
        dt=res.dt,
        substeps=1,
        diverged=res.diverged,
    )
    with pytest.raises(InputError, match="is empty"):
        export_html({"x": empty}, tmp_path / "a.html")
    import sysconfig

    ur5 = (
        Path(sysconfig.get_paths()["purelib"])
        / "cmeel.prefix/share/example-robot-data/robots"
        / "ur_description/urdf/ur5_robot.urdf"
    )
    with pytest.raises(InputError, match="has 3 joints but the model ur5_robot.urdf has 6"):
        export_html(res, tmp_path / "b.html", RobotModel(ur5, tool_frame="tool0"))
    with pytest.raises(InputError, match="does not exist"):
        export_html(res, tmp_path / "missing" / "c.html")
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if os.access(locked, os.W_OK):  # root ignores permission bits: use a read-only path
            target = Path("/proc/armfuzzy.html")
        else:
            target = locked / "d.html"
        with pytest.raises((InputError, OSError)):
            export_html(res, target)
    finally:
        locked.chmod(0o700)
    assert list(locked.iterdir()) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["locked"]
    with pytest.raises(InputError, match="nothing to animate"):
        export_html({}, tmp_path / "e.html")


def test_another_urdf_animates(tmp_path):
    """A UR5 from example-robot-data (mesh visuals) exports too."""
    import sysconfig

    from armfuzzy import OpenLoop, simulate

    ur5 = (
        Path(sysconfig.get_paths()["purelib"])
        / "cmeel.prefix/share/example-robot-data/robots"
        / "ur_description/urdf/ur5_robot.urdf"
    )
    robot = RobotModel(ur5, tool_frame="tool0")
    res = simulate(robot, OpenLoop(np.zeros(6)), 0.5, np.linspace(-0.5, 0.5, 6))
    path = export_html(res, tmp_path / "ur5.html", robot)
    assert path.stat().st_size > 1e5


@pytest.mark.browser
def test_renders_in_headless_chromium_and_animates(runs, page, tmp_path):
    # An empty scene with the same camera and grid, as the blank reference.
    window, _ = build_scene({"smc": runs["smc"], "afsmc": runs["afsmc"]}, RobotModel())
    window.tree["meshcat"].pop("armfuzzy")
    blank_html = tmp_path / "blank.html"
    blank_html.write_text(window.get_scene())
    blank = _screenshot(blank_html, tmp_path / "blank.png", 1000)
    netlog = tmp_path / "net.json"
    early = _screenshot(page, tmp_path / "early.png", 300, netlog=netlog)
    late = _screenshot(page, tmp_path / "late.png", 2500)
    changed_vs_blank = np.abs(early - blank).sum(axis=2) > 60
    assert changed_vs_blank.mean() > 0.003, changed_vs_blank.mean()  # the arms are drawn
    # the arms' colours are on screen: saturated red (SMC) and green (AFSMC) pixels
    red = (early[..., 0] > 150) & (early[..., 1] < 90) & (early[..., 2] < 90)
    green = (early[..., 1] > 120) & (early[..., 0] < 100) & (early[..., 2] < 100)
    assert red.sum() > 50 and green.sum() > 50
    moved = np.abs(late - early).sum(axis=2) > 60
    assert moved.mean() > 0.001, moved.mean()  # the animation advanced
    # Nothing was requested from the network by the page. Control: the same check catches a page
    # that loads one image from a (closed) local port.
    assert _page_requests(netlog) == []
    control = tmp_path / "control.html"
    control.write_text('<html><body><img src="http://127.0.0.1:9/x.png"></body></html>')
    control_log = tmp_path / "control.json"
    _screenshot(control, tmp_path / "control.png", 300, netlog=control_log)
    assert _page_requests(control_log) == ["http://127.0.0.1:9/x.png"]


def _page_requests(netlog: Path) -> list[str]:
    """URLs the page itself asked for (Chromium's own background requests have no origin),
    excluding the data: URLs meshcat's commands are embedded as."""
    text = netlog.read_text().rstrip()
    log = json.loads(text if text.endswith("}") else text.rstrip(",") + "]}")
    start_job = log["constants"]["logEventTypes"]["URL_REQUEST_START_JOB"]
    urls = []
    for event in log["events"]:
        params = event.get("params")
        if event["type"] != start_job or not isinstance(params, dict):
            continue
        if params.get("initiator") == "not an origin":
            continue
        url = params.get("url", "")
        if url and not url.startswith(("data:", "file:", "blob:")):
            urls.append(url)
    return sorted(set(urls))

"""Meshcat HTML export: content, equivalence with meshcat's server, kinematics, a real browser."""

from __future__ import annotations

import base64
import json
import os
import re
import shutil
import subprocess
import tempfile
import threading
from pathlib import Path

import numpy as np
import pytest
import umsgpack
from meshcat.servers.zmqserver import VIEWER_ROOT
from PIL import Image

from armfuzzy import InputError, RobotModel
from armfuzzy.report.animation import StaticSceneWindow, build_scene, export_html, page_html
from armfuzzy.sim.result import SimulationResult
from armfuzzy.studies.experiment import run_scenario
from armfuzzy.studies.scenarios import get_scenario

SHORT = get_scenario("pick-and-place").with_(duration=3.0)
CLOCK_ROWS = 40  # screenshot rows the clock overlay occupies (top left)
VIEWER_BYTES = len(Path(VIEWER_ROOT, "main.min.js").read_text())
ROBOTS = Path(__import__("sysconfig").get_paths()["purelib"]) / (
    "cmeel.prefix/share/example-robot-data/robots"
)
UR5 = ROBOTS / "ur_description/urdf/ur5_robot.urdf"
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


def _chromium_run(html: Path, budget_ms: int, *extra: str) -> str:
    args = [
        _chromium(),
        *CHROMIUM_FLAGS,
        f"--user-data-dir={tempfile.mkdtemp()}",
        f"--virtual-time-budget={budget_ms}",
        *extra,
        html.resolve().as_uri(),
    ]
    done = subprocess.run(args, capture_output=True, text=True, timeout=180, check=True)
    return done.stdout


def _screenshot(html: Path, png: Path, budget_ms: int, netlog: Path | None = None) -> np.ndarray:
    extra = [f"--screenshot={png}"]
    if netlog is not None:
        extra.append(f"--log-net-log={netlog}")
    _chromium_run(html, budget_ms, *extra)
    return np.asarray(Image.open(png).convert("RGB"), dtype=float)


def _red(img: np.ndarray) -> np.ndarray:
    return (img[..., 0] > 150) & (img[..., 1] < 90) & (img[..., 2] < 90)


def _green(img: np.ndarray) -> np.ndarray:
    return (img[..., 1] > 120) & (img[..., 0] < 100) & (img[..., 2] < 100)


def _blank_page(runs, path: Path) -> Path:
    """The two-run page without the arms and their paths: camera, grid, labels and clock only."""
    window, built = build_scene({"smc": runs["smc"], "afsmc": runs["afsmc"]}, RobotModel())
    window.tree["meshcat"].pop("armfuzzy")
    path.write_text(page_html(window, built))
    return path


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


def test_matches_meshcats_own_server_page(runs):
    """The in-process page equals what meshcat's ZMQ server returns for the same commands (its
    life-cycle managed here: started, used, and shut down with no process left), and the exported
    page is that page plus armfuzzy's two marked blocks, nothing else changed."""
    import meshcat

    replay, built = _recorded_commands(runs)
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
    # Two copies of the arm: the second names the first's geometries (a shared box) by UUID.
    objects = [c.lower() for c in replay if c.lower()["type"] == "set_object"]
    assert any(o["object"]["geometries"] == [] for o in objects)
    assert " ".join(ours.get_scene().split()) == " ".join(served.split())
    ours.title = built["title"]  # what export_html sets: the scenario and the runs
    exported = page_html(ours, built)
    assert f"<title>{built['title']}</title>" in exported and "(smc, afsmc)" in built["title"]
    blocks = re.findall(r"<!-- armfuzzy: [^>]*-->.*?</script>", exported, flags=re.S)
    assert len(blocks) == 2
    stripped = re.sub(r"<!-- armfuzzy: [^>]*-->.*?</script>", "", exported, flags=re.S)
    stripped = stripped.replace(f"<title>{built['title']}</title>", "<title>MeshCat</title>")
    assert " ".join(stripped.split()) == " ".join(served.split())


def _recorded_commands(runs):
    """The exact command sequence build_scene sends, captured by a recording window."""

    class Recorder(StaticSceneWindow):
        def __init__(self):
            super().__init__()
            self.commands = []

        def send(self, command):
            self.commands.append(command)
            super().send(command)

    import armfuzzy.report.animation as anim

    original = anim.StaticSceneWindow
    anim.StaticSceneWindow = Recorder
    try:
        window, built = anim.build_scene(runs, RobotModel(), fps=10)
    finally:
        anim.StaticSceneWindow = original
    return window.commands, built


def _fabricated(n: int, seconds: float = 0.5, dt: float = 1e-3) -> SimulationResult:
    """A run of an n-joint arm with smooth joint motions: page sizes need no simulation."""
    t = np.arange(0.0, seconds + 1e-12, dt)
    q = 0.3 * np.sin(np.outer(t, np.arange(1, n + 1)))
    zero = np.zeros_like(q)
    return SimulationResult(
        t=t, q=q, v=zero, tau=zero, tau_d=zero, signals={}, dt=dt, substeps=1, diverged=np.False_
    )


def _commands(page: str) -> list[dict]:
    """Every meshcat command embedded in a page, decoded, in page order."""
    payloads = re.findall(r'fetch\("data:application/octet-binary;base64,([^"]*)"\)', page)
    return [umsgpack.unpackb(base64.b64decode(p)) for p in payloads]


def _visual_meshes(urdf: Path) -> list[Path]:
    """The mesh files of the URDF's visual elements (read from the XML, not through Pinocchio)."""
    import xml.etree.ElementTree as ET

    files = []
    for mesh in ET.parse(urdf).getroot().iterfind(".//visual/geometry/mesh"):
        name = mesh.get("filename")
        # package://example-robot-data/robots/ur_description/meshes/...
        files.append(ROBOTS.parents[1] / name.removeprefix("package://"))
    return files


@pytest.fixture(scope="module")
def ur5():
    return RobotModel(UR5, tool_frame="tool0")


def test_each_geometry_is_embedded_once_and_every_reference_resolves(ur5):
    meshes = _visual_meshes(UR5)
    assert len(meshes) == 7 and all(m.is_file() for m in meshes)
    runs = {f"run{k}": _fabricated(ur5.n) for k in range(6)}
    window, built = build_scene(runs, ur5, fps=10)
    assert len({colour for _, colour, _ in built["labels"]}) == 6  # six distinct run colours
    objects = [
        c["object"] for c in _commands(page_html(window, built)) if c["type"] == "set_object"
    ]
    embedded = [g["uuid"] for o in objects for g in o.get("geometries", [])]
    assert len(embedded) == len(set(embedded))  # nothing embedded twice
    named = [o["object"]["geometry"] for o in objects if "geometry" in o["object"]]
    assert set(named) <= set(embedded)  # every object's geometry is in the page
    mesh_data = [g for o in objects for g in o["geometries"] if g["type"] == "_meshfile"]
    # One per distinct mesh file, carrying that file's text.
    assert len(mesh_data) == len(set(meshes))
    assert sorted(g["data"] for g in mesh_data) == sorted(m.read_text() for m in set(meshes))
    # ...named by all six copies of each of the 7 visuals.
    mesh_uuids = {g["uuid"] for g in mesh_data}
    assert sum(u in mesh_uuids for u in named) == 6 * len(meshes)


def test_six_copies_of_a_mesh_arm_cost_little_more_than_one(ur5):
    """Sizes without the viewer (852 kB of main.min.js in every page)."""

    def size(n_runs: int) -> int:
        window, built = build_scene({f"r{k}": _fabricated(ur5.n) for k in range(n_runs)}, ur5)
        return len(page_html(window, built)) - VIEWER_BYTES

    one, six = size(1), size(6)
    mesh_bytes = sum(m.stat().st_size for m in set(_visual_meshes(UR5)))
    assert one > 4 / 3 * mesh_bytes  # the meshes are in the page, base64-encoded
    assert six < 1.3 * one, (one, six)


def test_page_grows_linearly_with_frames(runs):
    """Raising fps adds only animation keys: one position and one quaternion key per frame and
    visual, 7 float64 (75 bytes in base64 at the least) plus their msgpack keys, ~120 bytes."""
    res = runs["smc"]
    sizes, frames = [], []
    for fps in (10, 20, 40):
        window, built = build_scene({"smc": res}, RobotModel(), fps=fps)
        sizes.append(len(page_html(window, built)))
        frames.append(len(built["frames"]["smc"]))
    n_visuals = len(_animation_tracks(window))
    per_frame = np.diff(sizes) / np.diff(frames)
    assert per_frame[1] == pytest.approx(per_frame[0], rel=0.01)
    assert 100 < per_frame[0] / n_visuals < 150, per_frame / n_visuals
    # What does not scale with frames (geometry, paths, overlay) is small beside the viewer.
    fixed = sizes[0] - per_frame[0] * frames[0] - VIEWER_BYTES
    assert 0 < fixed < 0.2 * VIEWER_BYTES, fixed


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
    for spacing in (-1.0, float("nan")):
        with pytest.raises(InputError, match="spacing must be a finite distance >= 0 m, got"):
            export_html(res, tmp_path / "f.html", spacing=spacing)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["locked"]


def test_another_urdf_animates(ur5, tmp_path):
    """A UR5 from example-robot-data (mesh visuals), simulated, exports with its meshes."""
    from armfuzzy import OpenLoop, simulate

    res = simulate(ur5, OpenLoop(np.zeros(6)), 0.5, np.linspace(-0.5, 0.5, 6))
    path = export_html(res, tmp_path / "ur5.html", ur5)
    mesh_bytes = sum(m.stat().st_size for m in set(_visual_meshes(UR5)))
    # The viewer plus every mesh, base64-encoded, plus a little scene and animation.
    assert path.stat().st_size > VIEWER_BYTES + 4 / 3 * mesh_bytes
    assert path.stat().st_size < 1.1 * (VIEWER_BYTES + 4 / 3 * mesh_bytes)


def test_run_names_are_escaped_in_labels(runs, tmp_path):
    name = '<b onclick="x()">A&B</b>'
    text = export_html({name: runs["smc"]}, tmp_path / "a.html").read_text()
    label = (
        '<div class="armfuzzy-label" data-run="&lt;b onclick=&quot;x()&quot;&gt;A&amp;B&lt;/b&gt;"'
    )
    assert label in text and name not in text


@pytest.mark.browser
@pytest.mark.slow
def test_renders_in_headless_chromium_and_animates(runs, page, tmp_path):
    # An empty scene with the same camera, grid, labels and clock, as the blank reference.
    blank = _screenshot(_blank_page(runs, tmp_path / "blank.html"), tmp_path / "blank.png", 1000)
    netlog = tmp_path / "net.json"
    early = _screenshot(page, tmp_path / "early.png", 300, netlog=netlog)
    late = _screenshot(page, tmp_path / "late.png", 2500)
    changed_vs_blank = np.abs(early - blank).sum(axis=2) > 60
    changed_vs_blank[:CLOCK_ROWS] = False  # the clock reads differently
    assert changed_vs_blank.mean() > 0.003, changed_vs_blank.mean()  # the arms are drawn
    # the arms' colours are on screen: saturated red (SMC) and green (AFSMC) pixels beyond the
    # labels' (in the blank too)
    assert (_red(early) & ~_red(blank)).sum() > 50
    assert (_green(early) & ~_green(blank)).sum() > 50
    moved = np.abs(late - early).sum(axis=2) > 60
    moved[:CLOCK_ROWS] = False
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


# Appended to a copy of a page: samples the clock's text and the animator's own time every 20 ms
# into the DOM. Under virtual time headless Chromium issues animation frames sparsely and
# irregularly (two loads with budgets 1 s and 2.5 s may show the clock in either order), so one
# load sampled over time is what shows the clock following the animation.
_PROBE = """<pre id="probe"></pre><script>
var samples = [];
setInterval(function () {
    samples.push([document.getElementById("armfuzzy-time").textContent, viewer.animator.time]);
    document.getElementById("probe").textContent = JSON.stringify(samples);
}, 20);
</script>"""


@pytest.mark.browser
@pytest.mark.slow
def test_labels_and_clock_in_headless_chromium(runs, page, tmp_path):
    html = page.read_text()
    probed = tmp_path / "probed.html"
    end = html.rindex("</body>")
    probed.write_text(html[:end] + _PROBE + html[end:])
    dom = _chromium_run(probed, 2500, "--dump-dom")
    labels = re.findall(
        r'<div class="armfuzzy-label" data-run="[^"]*" style="([^"]*)">([^<]*)</div>', dom
    )
    assert [text for _, text in labels] == ["smc", "afsmc"]
    styles = [
        dict(kv.split(": ", 1) for kv in style.rstrip(";").split("; ")) for style, _ in labels
    ]
    assert [st["color"] for st in styles] == ["rgb(214, 39, 40)", "rgb(44, 160, 44)"]  # run colours
    assert all("display" not in st for st in styles)  # on screen
    x = [float(st["left"].removesuffix("px")) for st in styles]
    y = [float(st["top"].removesuffix("px")) for st in styles]
    # The copies stand at -/+ spacing/2 before a camera on x = 0, so their labels do at mirror
    # places of the 800 px wide window, at one height in its upper part.
    assert 0 < x[0] < 400 < x[1] < 800 and x[0] + x[1] == pytest.approx(800, abs=2)
    assert y[0] == pytest.approx(y[1], abs=1) and 0 < y[0] < 300
    samples = json.loads(re.search(r'<pre id="probe">(.*?)</pre>', dom).group(1))
    assert len(samples) >= 10
    shown = []
    for text, animator_time in samples:
        match = re.fullmatch(r"t = (\d+\.\d\d) s / 3\.00 s", text)
        assert match, text
        shown.append(float(match.group(1)))
        # The animator's clock, to the label's rounding (0.005 s) and one frame (1/60 s): the
        # probe reads both between frames, and the clock runs on while a loaded machine paints.
        assert shown[-1] == pytest.approx(animator_time, abs=0.005 + 1 / 60)
    assert all(np.diff(shown) >= 0) and shown[-1] > shown[0], shown  # it advanced

    # In a screenshot (a taller viewport than --dump-dom's, so other pixel places): each label is
    # drawn in its colour above its own copy. The blank page has the labels but no arms.
    img = _screenshot(page, tmp_path / "labels.png", 1000)
    blank = _screenshot(_blank_page(runs, tmp_path / "blank.html"), tmp_path / "blank.png", 1000)
    centres = {}
    for name, colour in (("smc", _red), ("afsmc", _green)):
        label, arm = colour(blank), colour(img) & ~colour(blank)
        assert label.sum() > 30 and (label & colour(img)).sum() > 0.9 * label.sum()
        assert arm.sum() > 50
        label_rows, label_cols = np.nonzero(label)
        arm_rows, arm_cols = np.nonzero(arm)
        assert label_rows.max() < arm_rows.min()  # above the arm
        centres[name] = (label_cols.mean(), arm_cols.mean())
    for name, other in (("smc", "afsmc"), ("afsmc", "smc")):
        label_x = centres[name][0]
        assert abs(label_x - centres[name][1]) < abs(label_x - centres[other][1])
    dom_blank = _chromium_run(tmp_path / "blank.html", 300, "--dump-dom")
    assert dom_blank.count('class="armfuzzy-label"') == 2


@pytest.mark.browser
@pytest.mark.slow
def test_shared_geometry_arriving_after_its_users_is_drawn(runs, tmp_path):
    """The second copy names the first copy's geometries; delay every command that carries one
    until the second copy's objects exist, and the second copy is still drawn."""
    window, built = build_scene({"smc": runs["smc"], "afsmc": runs["afsmc"]}, RobotModel())
    for name in ("smc", "afsmc"):  # no tool paths: only the link boxes are in the run colours
        for path in ("tool_path", "reference_path"):
            window.tree["meshcat"]["armfuzzy"][name].pop(path, None)
    html = page_html(window, built)
    carriers = 0

    def delay(match: re.Match) -> str:
        nonlocal carriers
        cmd = umsgpack.unpackb(base64.b64decode(match.group(1)))
        if cmd["type"] == "set_object" and cmd["object"]["geometries"]:
            carriers += 1
            return f"setTimeout(function () {{ {match.group(0)} }}, 400);"
        return match.group(0)

    pattern = r'fetch\("data:application/octet-binary;base64,([^"]*)"\)[^;]*;'
    late = re.sub(pattern, delay, html)
    assert carriers >= 3
    afsmc = [
        c["object"]
        for c in _commands(html)
        if c["type"] == "set_object" and c["path"].startswith("/meshcat/armfuzzy/afsmc/")
    ]
    assert afsmc and all(o["geometries"] == [] for o in afsmc)  # afsmc carries no geometry
    (tmp_path / "late.html").write_text(late)
    blank = _screenshot(_blank_page(runs, tmp_path / "blank.html"), tmp_path / "blank.png", 1500)
    img = _screenshot(tmp_path / "late.html", tmp_path / "late.png", 1500)
    assert (_red(img) & ~_red(blank)).sum() > 50
    assert (_green(img) & ~_green(blank)).sum() > 50
    # Control: without the sharing script the second copy is not drawn.
    unshared = re.sub(r"<!-- armfuzzy: shared geometries -->.*?</script>", "", late, flags=re.S)
    (tmp_path / "unshared.html").write_text(unshared)
    img = _screenshot(tmp_path / "unshared.html", tmp_path / "unshared.png", 1500)
    assert (_green(img) & ~_green(blank)).sum() < 10

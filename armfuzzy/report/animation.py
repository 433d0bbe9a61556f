"""Meshcat animations of simulation results, exported as one self-contained static HTML file.

The page is built the way meshcat's own server builds its static page
(``meshcat.servers.zmqserver``: the scene tree's commands, each encoded by ``create_command``,
after the packaged ``main.min.js``), but without starting that server: :class:`StaticSceneWindow`
is the ``window`` object ``meshcat.Visualizer(window=...)`` accepts, and it keeps the scene tree
in-process. So export needs no port, no subprocess and no browser, and runs in parallel; the tests
check the page equals the one meshcat's real server returns for the same commands.

Geometry is the robot's :attr:`~armfuzzy.robot.model.RobotModel.visual_model`: the URDF's visual
elements through Pinocchio, or the ``GeometryModel`` of a ``RobotWrapper`` or given with a
``pinocchio.Model``; boxes, cylinders, spheres and mesh files (STL, OBJ, DAE, embedded in the
page) are supported. A robot without visual geometry (a bare ``pinocchio.Model``, a URDF with no
``<visual>``) is drawn as a stick figure: a thin cylinder from each joint to the next one and to
the tool frame, a sphere at each joint. The animation is sampled at ``fps`` frames per second of simulated time, so the player's real-time
playback matches the run; the reference and actual tool paths are drawn as lines.

Each distinct geometry is embedded once. Meshcat parses every ``set_object`` command on its own,
so a geometry cannot be shared through three.js's scene JSON across commands; instead the first
object that uses a geometry carries it and every later one names it by UUID only
(:class:`SharedGeometry`), and a short script before the commands (``_SHARE_JS``) keeps each
parsed geometry by UUID in the page and hands it to the objects that name it: six copies of a
mesh arm cost about as much as one. A second script (``_OVERLAY``) labels each copy with its
run name in its colour and shows the animation clock (``viewer.animator.time``).
"""

from __future__ import annotations

import hashlib
import html
import json
import uuid
from collections.abc import Mapping
from pathlib import Path

import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
import umsgpack
from meshcat.animation import Animation
from meshcat.servers.tree import SceneTree, find_node, walk
from meshcat.servers.zmqserver import VIEWER_ROOT, create_command

from ..core.errors import InputError
from ..core.files import check_output_file, write_text_atomic
from ..robot.model import RobotModel
from ..sim.result import SimulationResult


def _registry_colours() -> dict[str, int]:
    from ..control.controllers import REGISTRY

    return {name: int(spec.colour.lstrip("#"), 16) for name, spec in REGISTRY.items()}


#: Colours of the copies in a multi-run page, by controller (from the controller registry; other
#: names take the first colour of ``_CYCLE`` no run of the page uses yet).
RUN_COLOURS = _registry_colours()
_CYCLE = (0x8C564B, 0xE377C2, 0x17BECF, 0xBCBD22, *RUN_COLOURS.values())


def _run_colours(names) -> dict[str, int]:
    """A colour per run: its controller's, else the first one free in the page (distinct for up
    to ten runs, then repeating)."""
    known = _registry_colours()
    colours = {name: known[name] for name in names if name in known}
    free = [c for c in _CYCLE if c not in colours.values()]
    others = [name for name in names if name not in colours]
    for k, name in enumerate(others):
        colours[name] = free[k % len(free)] if free else _CYCLE[k % len(_CYCLE)]
    return colours


class StaticSceneWindow:
    """A meshcat window that keeps the scene tree in-process and renders it to static HTML.

    It follows the scene-tree logic of meshcat's ZMQ server (``handle_zmq``) for the commands a
    static page can hold: ``set_object``, ``set_transform``, ``set_property``, ``set_animation``
    and ``delete``.
    """

    def __init__(self, title: str = "MeshCat") -> None:
        self.tree = SceneTree()
        self.title = title  # the page's <title> (meshcat's own by default)

    def send(self, command) -> None:
        """Apply one meshcat command (``meshcat.commands.*``) to the scene tree."""
        data = command.lower()
        cmd = data["type"]
        path = [p for p in data["path"].split("/") if p]
        blob = umsgpack.packb(data)
        if cmd == "set_transform":
            find_node(self.tree, path).transform = blob
        elif cmd == "set_object":
            node = find_node(self.tree, path)
            node.object = blob
            node.properties = []
        elif cmd == "set_property":
            find_node(self.tree, path).properties.append(blob)
        elif cmd == "set_animation":
            find_node(self.tree, path).animation = blob
        elif cmd == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = SceneTree()
        else:
            raise InputError(f"a static page cannot hold a {cmd!r} command")

    def get_scene(self, before_commands: str = "", after_commands: str = "") -> str:
        """The static page, assembled as meshcat's server does it.

        Parameters
        ----------
        before_commands, after_commands : str
            HTML inserted between the viewer's script and the scene commands' script, and after
            the commands' script. Empty (the default), the page is meshcat's own, up to
            whitespace.
        """
        commands = []
        for node in walk(self.tree):
            if node.object is not None:
                commands.append(create_command(node.object))
            commands.extend(create_command(p) for p in node.properties)
            if node.transform is not None:
                commands.append(create_command(node.transform))
            if node.animation is not None:
                commands.append(create_command(node.animation))
        main_js = Path(VIEWER_ROOT, "main.min.js").read_text()
        return _PAGE.format(
            title=html.escape(self.title),
            mainminjs=main_js,
            commands="".join(commands),
            before_commands=before_commands,
            after_commands=after_commands,
        )


# The page template of meshcat 0.3's server (``get_scene``), so both produce the same document,
# with two insertion points for armfuzzy's scripts.
_PAGE = """
                <!DOCTYPE html>
                <html>
                    <head> <meta charset=utf-8> <title>{title}</title> </head>
                    <body>
                        <div id="meshcat-pane">
                        </div>
                        <script>
                            {mainminjs}
                        </script>
                        {before_commands}
                        <script>
                            var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
                            {commands}
                        </script>
                        {after_commands}
                         <style>
                            body {{margin: 0; }}
                            #meshcat-pane {{
                                width: 100vw;
                                height: 100vh;
                                overflow: hidden;
                            }}
                        </style>
                        <script id="embedded-json"></script>
                    </body>
                </html>
            """


# Runs before the commands (whose fetch() promises resolve later, in any order): every geometry
# three.js's ObjectLoader parses is kept by UUID, and an object naming a geometry its own command
# does not carry gets the kept one, or an empty placeholder swapped for it when it arrives.
# MeshCat.THREE is the three.js instance the packaged viewer uses; ExtensibleObjectLoader's
# parseObject ends in ObjectLoader.prototype.parseObject for every non-"_meshfile_object" type.
_SHARE_JS = """<!-- armfuzzy: shared geometries -->
<script>
(function () {
    var THREE = MeshCat.THREE;
    var kept = {};
    var waiting = {};
    var parseObject = THREE.ObjectLoader.prototype.parseObject;
    THREE.ObjectLoader.prototype.parseObject = function (data, geometries, materials, textures,
                                                         animations) {
        Object.keys(geometries).forEach(function (id) {
            var geometry = geometries[id];
            if (id in kept || geometry.userData.armfuzzyPlaceholder) return;
            kept[id] = geometry;
            (waiting[id] || []).forEach(function (object) { object.geometry = geometry; });
            delete waiting[id];
            if (window.viewer) window.viewer.set_dirty();
        });
        var id = data.geometry;
        var absent = id !== undefined && geometries[id] === undefined;
        if (absent && !(id in kept)) {
            var placeholder = new THREE.BufferGeometry();
            placeholder.userData.armfuzzyPlaceholder = true;
            geometries[id] = placeholder;
        } else if (absent) {
            geometries[id] = kept[id];
        }
        var object = parseObject.call(this, data, geometries, materials, textures, animations);
        if (absent && !(id in kept)) (waiting[id] = waiting[id] || []).push(object);
        return object;
    };
})();
</script>
"""

# Labels above each copy, kept on their arm as the camera moves, and the animation clock. The
# animator's ``time`` is what its own time scrubber shows: the latest action time while playing,
# the clip's end once it has finished.
_OVERLAY = """<!-- armfuzzy: labels, clock and the traces' legend -->
<div id="armfuzzy-overlay">
<div id="armfuzzy-time">t = {t0:.2f} s</div>
<div id="armfuzzy-legend">{heading}<br>
<span class="armfuzzy-swatch" style="background: #000"></span> reference tool path<br>
<span class="armfuzzy-swatch" style="background: #888"></span> actual tool path (in each run's
colour)</div>
{labels}
</div>
<style>
    #armfuzzy-overlay {{position: fixed; left: 0; top: 0; width: 100vw; height: 100vh;
        pointer-events: none; font: bold 16px/1.25 sans-serif;}}
    #armfuzzy-time {{position: absolute; left: 10px; top: 8px; padding: 2px 8px; color: #000;
        background: rgba(255, 255, 255, 0.85); font-variant-numeric: tabular-nums;}}
    #armfuzzy-legend {{position: absolute; left: 10px; bottom: 10px; padding: 4px 8px;
        color: #000; background: rgba(255, 255, 255, 0.85); font-weight: normal;}}
    .armfuzzy-swatch {{display: inline-block; width: 22px; height: 3px; vertical-align: middle;}}
    .armfuzzy-label {{position: absolute; transform: translate(-50%, -100%); padding: 1px 6px;
        background: rgba(255, 255, 255, 0.8); white-space: nowrap;}}
</style>
<script>
(function () {{
    var config = {config};
    var THREE = MeshCat.THREE;
    var clock = document.getElementById("armfuzzy-time");
    var labels = document.querySelectorAll(".armfuzzy-label");
    var point = new THREE.Vector3();
    function update() {{
        var t = config.t0 + (viewer.animator ? viewer.animator.time : 0);
        clock.textContent = "t = " + t.toFixed(2) + " s / " + config.t_end.toFixed(2) + " s";
        var rect = viewer.renderer.domElement.getBoundingClientRect();
        viewer.scene.updateMatrixWorld();
        labels.forEach(function (label, k) {{
            point.fromArray(config.anchors[k]);
            viewer.scene.localToWorld(point);
            point.project(viewer.camera);
            var shown = point.z < 1 && Math.abs(point.x) <= 1 && Math.abs(point.y) <= 1;
            label.style.display = shown ? "" : "none";
            label.style.left = (rect.left + 0.5 * (point.x + 1) * rect.width) + "px";
            label.style.top = (rect.top + 0.5 * (1 - point.y) * rect.height) + "px";
        }});
        requestAnimationFrame(update);
    }}
    update();
}})();
</script>
"""


def page_html(window: StaticSceneWindow, built: dict) -> str:
    """The exported page: meshcat's static page of ``window`` with the geometry-sharing script
    before the commands and the labels and clock after them.

    Parameters
    ----------
    window : StaticSceneWindow
        The scene, from :func:`build_scene`.
    built : dict
        What :func:`build_scene` returned with it (labels, anchors, time span).
    """
    labels = "\n".join(
        f'<div class="armfuzzy-label" data-run="{html.escape(name)}" style="color: {colour}">'
        f"{html.escape(name)}</div>"
        for name, colour, _ in built["labels"]
    )
    config = {
        "anchors": [list(anchor) for _, _, anchor in built["labels"]],
        "t0": built["t0"],
        "t_end": built["t_end"],
    }
    # "</" would end the script element early; JSON allows "<\/" for it.
    config_js = json.dumps(config).replace("</", "<\\/")
    heading = html.escape(built.get("title", "armfuzzy"))
    overlay = _OVERLAY.format(t0=built["t0"], labels=labels, config=config_js, heading=heading)
    return window.get_scene(before_commands=_SHARE_JS, after_commands=overlay)


class SharedGeometry(mg.Geometry):
    """A geometry embedded in the page by an earlier object, named here by its UUID only.

    Parameters
    ----------
    geometry : meshcat.geometry.Geometry
        The geometry as first embedded.
    """

    def __init__(self, geometry: mg.Geometry):
        super().__init__()
        self.uuid = geometry.uuid
        self._intrinsic = geometry.intrinsic_transform()

    def intrinsic_transform(self) -> np.ndarray:
        """The shared geometry's own transform (4, 4)."""
        return self._intrinsic

    def lower_in_object(self, object_data: dict) -> str:
        """Name the geometry without adding it to the object's ``geometries``."""
        return self.uuid


def _content_uuid(geom: mg.Geometry) -> str:
    """A UUID from what the geometry is (type, sizes, mesh bytes), so identical meshes, in one
    arm or in several copies, are one geometry and the same results export to the same file."""
    lowered = dict(geom.lower({}))
    lowered.pop("uuid", None)
    digest = hashlib.sha256(umsgpack.packb(lowered)).hexdigest()
    return str(uuid.uuid5(uuid.NAMESPACE_URL, f"armfuzzy/geometry/{digest}"))


def _visual_model(robot: RobotModel) -> tuple[pin.GeometryModel, bool]:
    """The geometry to draw and whether it is the stick figure of :func:`_skeleton`.

    The robot's own visual model (built from its URDF with its package folders and locked
    joints, or the one of its ``RobotWrapper`` / ``pinocchio.Model`` source), unless it has none
    or it is empty: an arm without visuals still shows its links as sticks.
    """
    geom = robot.visual_model
    if geom is None or geom.ngeoms == 0:
        return _skeleton(robot), True
    return geom, False


def _skeleton(robot: RobotModel) -> pin.GeometryModel:
    """A stick figure of the arm: in each joint's frame, a cylinder from the joint to each
    child joint (and to the tool frame), and a sphere at each joint. Its size follows the reach."""
    model = robot.model
    radius = 0.02 * _reach(robot)
    geom = pin.GeometryModel()
    z_axis = np.array([0.0, 0.0, 1.0])

    def stick(name: str, joint: int, end: np.ndarray) -> None:
        length = float(np.linalg.norm(end))
        if length < 1e-9:  # coincident joint frames: nothing to draw between them
            return
        rotation = pin.Quaternion.FromTwoVectors(z_axis, end / length).matrix()
        placement = pin.SE3(rotation, 0.5 * end)
        obj = pin.GeometryObject(name, joint, placement, pin.coal.Cylinder(radius, length))
        obj.meshColor = np.array([0.55, 0.55, 0.6, 1.0])
        geom.addGeometryObject(obj)

    for j in range(1, model.njoints):
        name = str(model.names[j])
        stick(f"{name}_link", int(model.parents[j]), np.array(model.jointPlacements[j].translation))
        ball = pin.GeometryObject(
            f"{name}_joint", j, pin.SE3.Identity(), pin.coal.Sphere(1.6 * radius)
        )
        ball.meshColor = np.array([0.2, 0.2, 0.2, 1.0])
        geom.addGeometryObject(ball)
    tool = model.frames[robot._tool_id]
    stick("tool_link", int(tool.parentJoint), np.array(tool.placement.translation))
    return geom


def _model_name(robot: RobotModel) -> str:
    return robot.urdf_path.name if robot.urdf_path is not None else robot._where


def _rgb(rgba: np.ndarray) -> int:
    r, g, b = (int(round(255 * float(np.clip(c, 0, 1)))) for c in rgba[:3])
    return (r << 16) + (g << 8) + b


def _capsule_mesh(radius: float, half_length: float, segments: int = 16) -> mg.Geometry:
    """A capsule along z (coal's axis) as triangles: meshcat has no capsule primitive."""
    rings = []
    for k in range(segments // 2 + 1):  # upper hemisphere, pole to equator
        polar = 0.5 * np.pi * k / (segments // 2)
        rings.append((radius * np.sin(polar), half_length + radius * np.cos(polar)))
    for k in range(segments // 2 + 1):  # lower hemisphere, equator to pole
        polar = 0.5 * np.pi * (1 + k / (segments // 2))
        rings.append((radius * np.sin(polar), -half_length + radius * np.cos(polar)))
    around = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    vertices = np.array(
        [(r * np.cos(a), r * np.sin(a), z) for r, z in rings for a in around], dtype=float
    )
    faces = []
    for i in range(len(rings) - 1):
        for j in range(segments):
            a, b = i * segments + j, i * segments + (j + 1) % segments
            c, d = a + segments, b + segments
            faces += [(a, c, b), (b, c, d)]
    return mg.TriangularMeshGeometry(vertices, np.array(faces, dtype=np.uint32))


def _meshcat_geometry(obj: pin.GeometryObject) -> tuple[mg.Geometry, np.ndarray]:
    """meshcat geometry of a visual object and the fixed transform from its frame."""
    shape = obj.geometry
    kind = type(shape).__name__
    correction = np.eye(4)
    if kind == "Box":
        geom = mg.Box(list(2.0 * np.asarray(shape.halfSide)))
    elif kind == "Sphere":
        geom = mg.Sphere(float(shape.radius))
    elif kind == "Cylinder":
        geom = mg.Cylinder(2.0 * float(shape.halfLength), float(shape.radius))
        # meshcat's cylinders run along y, URDF's along z.
        correction = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], float)
    elif kind == "Capsule":  # MJCF arms are mostly capsules
        geom = _capsule_mesh(float(shape.radius), float(shape.halfLength))
    elif kind == "Ellipsoid":
        geom = mg.Ellipsoid(list(np.asarray(shape.radii, dtype=float)))
    elif obj.meshPath and Path(obj.meshPath).suffix.lower() in (".stl", ".obj", ".dae"):
        suffix = Path(obj.meshPath).suffix.lower()
        loader = {
            ".stl": mg.StlMeshGeometry,
            ".obj": mg.ObjMeshGeometry,
            ".dae": mg.DaeMeshGeometry,
        }[suffix]
        geom = loader.from_file(obj.meshPath)
        correction = np.diag([*np.asarray(obj.meshScale, dtype=float), 1.0])
    else:
        raise InputError(f"visual {obj.name!r}: geometry {kind} ({obj.meshPath}) is not supported")
    return geom, correction


def _decimate(result: SimulationResult, fps: float) -> np.ndarray:
    """Sample indices at ``fps`` frames per second of simulated time (first and last kept)."""
    t = result.t
    frame_times = np.arange(0.0, t[-1] - t[0] + 1e-9, 1.0 / fps) + t[0]
    idx = np.searchsorted(t, frame_times - 1e-9)
    return np.unique(np.minimum(idx, t.size - 1))


def build_scene(
    runs: Mapping[str, SimulationResult],
    robot: RobotModel,
    *,
    fps: float = 30.0,
    spacing: float | None = None,
) -> tuple[StaticSceneWindow, dict]:
    """Put the arm of every run and its animation in a scene.

    Parameters
    ----------
    runs : mapping of name to SimulationResult
        Single-run results of ``robot``'s model, in the order the copies stand along world x.
    robot : RobotModel
        The arm the runs were simulated on; its :attr:`~armfuzzy.robot.model.RobotModel.visual_model`
        is drawn, or a stick figure of its links where it has none.
    fps : float
        Frames per simulated second.
    spacing : float, optional
        Distance [m] between neighbouring copies along world x; default 6.5/3 of the arm's reach
        (6.5 m for the thesis arm, whose reach is 3 m).

    Returns
    -------
    window : StaticSceneWindow
        The scene.
    built : dict
        What was built, for checks and for :func:`page_html`: ``frames`` and ``paths`` per run,
        ``labels`` (name, CSS colour, world anchor [m]) per run, the animation's ``t0`` and
        ``t_end`` [s], and ``embedded``, the UUID of every geometry embedded once.
    """
    if not runs:
        raise InputError("nothing to animate: no results given")
    for name, res in runs.items():
        if res.batched:
            raise InputError(f"run {name!r} is a batch; animate one member (result.member(i))")
        if res.t.size < 2:
            raise InputError(f"run {name!r} is empty: it has {res.t.size} sample(s)")
        if res.n_joints != robot.n:
            raise InputError(
                f"run {name!r} has {res.n_joints} joints but the model {_model_name(robot)} has "
                f"{robot.n}"
            )
    if not (np.isfinite(fps) and fps > 0):
        raise InputError(f"fps must be > 0, got {fps}")
    rates = [1.0 / float(np.median(np.diff(r.t))) for r in runs.values() if r.t.size > 1]
    if rates and fps > min(rates) * (1 + 1e-9):
        raise InputError(
            f"fps {fps:g} is above the {min(rates):g} samples per second the results hold"
        )
    reach = _reach(robot)
    if spacing is None:
        spacing = 6.5 / 3.0 * reach
    if not (np.isfinite(spacing) and spacing >= 0):
        raise InputError(f"spacing must be a finite distance >= 0 m, got {spacing}")

    window = StaticSceneWindow()
    vis = meshcat.Visualizer(window=window)
    geom_model, skeleton = _visual_model(robot)
    geom_data = geom_model.createData()
    model, data = robot.model, robot.model.createData()
    shapes = [_meshcat_geometry(obj) for obj in geom_model.geometryObjects]
    for geom, _ in shapes:
        geom.uuid = _content_uuid(geom)
    embedded: set[str] = set()

    n_runs = len(runs)
    offsets = {
        name: np.array([spacing * (k - (n_runs - 1) / 2), 0.0, 0.0]) for k, name in enumerate(runs)
    }
    animation = Animation(default_framerate=fps)
    colours = _run_colours(list(runs))
    built: dict = {"frames": {}, "paths": {}, "labels": [], "embedded": embedded}
    lowest = 0.0
    for name, res in runs.items():
        colour = colours[name]
        offset = offsets[name]
        root = vis["armfuzzy"][name]
        for obj, (geom, _) in zip(geom_model.geometryObjects, shapes):
            kind = type(obj.geometry).__name__
            # Copies are told apart by their boxes (the thesis arm's links) or sticks.
            tinted = "Box" in kind or (skeleton and kind == "Cylinder")
            tint = colour if n_runs > 1 and obj.parentJoint > 0 and tinted else _rgb(obj.meshColor)
            material = mg.MeshLambertMaterial(color=tint, reflectivity=0.6)
            # The first object using a geometry carries it; the page's script shares it.
            shared = geom if geom.uuid not in embedded else SharedGeometry(geom)
            embedded.add(geom.uuid)
            mesh = mg.Mesh(shared, _stable(material, f"{name}/{obj.name}/material"))
            root[obj.name].set_object(_stable(mesh, f"{name}/{obj.name}"))

        def place(target, q, offset=offset):
            """Set every visual's world pose for joint angles ``q`` under ``target``."""
            pin.forwardKinematics(model, data, q)
            pin.updateGeometryPlacements(model, data, geom_model, geom_data, q)
            for g, (obj, (_, correction)) in enumerate(zip(geom_model.geometryObjects, shapes)):
                pose = geom_data.oMg[g].homogeneous @ correction
                pose[:3, 3] += offset
                target[obj.name].set_transform(pose)

        frames = _decimate(res, fps)
        built["frames"][name] = frames
        for f, i in enumerate(frames):
            with animation.at_frame(vis, f) as frame:
                place(frame["armfuzzy"][name], res.q[i])
        # Tool paths in the world: actual (the run's colour) and reference (black, dashed look).
        # Paths need no 1 kHz detail: at most ~2,000 points keep the page small.
        stride = max(1, res.t.size // 2000)
        tool = robot.tool_position(res.q[::stride]) + offset
        built["paths"][name] = tool
        root["tool_path"].set_object(_line(tool, colour, f"{name}/tool_path"))
        if "q_d" in res.signals:
            ref = robot.tool_position(res.signal("q_d")[::stride]) + offset
            root["reference_path"].set_object(_line(ref, 0x000000, f"{name}/reference_path"))
        lowest = min(lowest, float(tool[:, 2].min()))
        place(root, res.q[0])  # the start pose, shown before the player starts
        # The label floats above the highest point the copy can reach, so it never hides it.
        built["labels"].append((name, f"#{colour:06x}", (float(offset[0]), 0.0, 1.1 * reach)))

    starts = {float(res.t[0]) for res in runs.values()}
    # The clock shows simulated time when the runs start together, else time since their starts.
    built["t0"] = starts.pop() if len(starts) == 1 else 0.0
    built["t_end"] = built["t0"] + max(len(f) - 1 for f in built["frames"].values()) / fps
    # A ground grid below the lowest point the arm can reach, a camera facing the arm plane.
    vis["/Grid"].set_transform(_translation([0.0, 0.0, min(lowest, -reach) - 0.05]))
    vis["/Axes"].set_property("visible", False)
    width = spacing * (n_runs - 1) + 2 * reach
    # meshcat's camera has a 75 deg vertical field of view (1.53 x the distance at the arms):
    # 1.3 reach frames an arm's reach above and below its base with a margin; 0.42 x the row
    # fits the row in a 16:9 or wider window (its horizontal field is 1.53 x the aspect).
    distance = max(1.3 * reach, 0.42 * width)
    vis["/Cameras/default"].set_transform(_translation([0.0, 0.0, 0.0]))
    # The camera lives in meshcat's y-up "rotated" frame: (x, y, z) there is world (x, -z, y).
    vis["/Cameras/default/rotated/<object>"].set_property("position", [0.0, 0.15 * reach, distance])
    vis.set_animation(animation, play=True, repetitions=1)
    scenarios = sorted(
        {str(r.meta.get("scenario")) for r in runs.values() if r.meta.get("scenario")}
    )
    what = ", ".join(scenarios) if scenarios else "simulation"
    built["title"] = f"armfuzzy: {what} ({', '.join(runs)})"
    window.title = built["title"]
    return window, built


def _stable(item, key: str):
    """Give a meshcat geometry/material a UUID derived from its place in the scene instead of a
    random one, so the same results always export to the same file."""
    item.uuid = str(uuid.uuid5(uuid.NAMESPACE_URL, f"armfuzzy/{key}"))
    return item


def _line(points: np.ndarray, colour: int, key: str) -> mg.Line:
    geometry = _stable(mg.PointsGeometry(points.T), key + "/points")
    material = _stable(mg.LineBasicMaterial(color=colour, linewidth=2), key + "/material")
    line = mg.Line(geometry, material)
    return _stable(line, key)


def _translation(p) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = p
    return m


def _reach(robot: RobotModel) -> float:
    """Upper bound of the tool's distance from the base [m]: sum of the joint offsets."""
    lengths = [
        np.linalg.norm(robot.model.jointPlacements[j].translation) for j in range(2, robot.n + 1)
    ]
    tool = np.linalg.norm(robot.model.frames[robot._tool_id].placement.translation)
    return float(sum(lengths) + tool) or 1.0


def _check_runs(runs: object, what: str) -> None:
    """A non-empty mapping of names to results whose positions are finite numbers."""
    if not isinstance(runs, Mapping):
        raise InputError(
            f"{what} takes a SimulationResult or a mapping of names to results, got "
            f"{type(runs).__name__}"
        )
    if not runs:
        raise InputError(f"{what}: nothing to animate (no runs given)")
    for name, res in runs.items():
        if not isinstance(res, SimulationResult):
            raise InputError(f"{what}: run {name!r} is a {type(res).__name__}, not a result")
        if not np.all(np.isfinite(res.q)):
            raise InputError(f"{what}: run {name!r} has non-finite positions: nothing to draw")


def export_html(
    runs: SimulationResult | Mapping[str, SimulationResult],
    path: str | Path,
    robot: RobotModel | None = None,
    *,
    fps: float = 30.0,
    spacing: float | None = None,
) -> Path:
    """Write the animation of one result, or of several named results side by side, as one
    self-contained HTML file that plays offline (meshcat's viewer embedded, no network).

    Each copy of the arm is labelled with its run name in its colour, the page shows the
    animation's simulated time, and each distinct mesh is embedded once however many copies use
    it.

    Parameters
    ----------
    runs : SimulationResult or mapping of name to SimulationResult
        Single-run results of ``robot``'s model. A lone result is named by its controller.
    path : str or Path
        File to write; its folder must exist. Written atomically: a failure leaves no file.
    robot : RobotModel, optional
        The arm the runs were simulated on; default the packaged thesis arm. Any source
        animates: a URDF, a ``RobotWrapper`` (its visual model), a ``pinocchio.Model`` (the
        ``visual_model`` given with it, else a stick figure of its links).
    fps : float
        Frames per simulated second (decimation; the player runs in real time).
    spacing : float, optional
        Distance [m] between the copies of the arm along world x; default 6.5/3 of the arm's
        reach (6.5 m for the thesis arm).

    Returns
    -------
    Path
        The file written.
    """
    robot = robot if robot is not None else RobotModel()
    path = check_output_file(path, "HTML file")
    if isinstance(runs, SimulationResult):
        runs = {str(runs.meta.get("controller", "run")): runs}
    _check_runs(runs, "export_html")
    window, built = build_scene(runs, robot, fps=fps, spacing=spacing)
    page = page_html(window, built)
    return write_text_atomic(path, page)

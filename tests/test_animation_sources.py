"""Animations of robots built from a RobotWrapper or a bare pinocchio.Model (no URDF path)."""

from __future__ import annotations

import base64
import re

import numpy as np
import pinocchio as pin
import pytest
import umsgpack

from armfuzzy import InputError, RobotModel, default_urdf_path, robots
from armfuzzy.report.animation import build_scene, export_html
from armfuzzy.sim.result import SimulationResult


def _fabricated(n: int, seconds: float = 0.5, dt: float = 1e-3) -> SimulationResult:
    """A run of an n-joint arm with smooth joint motions (no simulation needed)."""
    t = np.arange(0.0, seconds + 1e-12, dt)
    q = 0.3 * np.sin(np.outer(t, np.arange(1, n + 1)))
    zero = np.zeros_like(q)
    return SimulationResult(
        t=t, q=q, v=zero, tau=zero, tau_d=zero, signals={}, dt=dt, substeps=1, diverged=np.False_
    )


def _ur5_urdf():
    return robots.data_dir() / robots.spec("ur5").urdf


def _tracks(window) -> dict[str, dict[str, np.ndarray]]:
    """{scene path: {"position": (F, 3), ...}} from the scene's set_animation command."""
    doc = umsgpack.unpackb(window.tree.animation)
    out = {}
    for entry in doc["animations"]:
        out[entry["path"].lstrip("/")] = {
            track["name"].lstrip("."): np.array(
                [k["value"] for k in sorted(track["keys"], key=lambda k: k["time"])], float
            )
            for track in entry["clip"]["tracks"]
        }
    return out


def _objects(window, run: str) -> dict[str, dict]:
    """The three.js JSON of every object of ``run`` (its set_object command), by object name."""
    node = window.tree["meshcat"]["armfuzzy"][run]
    return {
        name: umsgpack.unpackb(child.object)["object"]
        for name, child in node.items()
        if child.object is not None
    }


def test_robot_wrapper_animates_with_its_meshes(tmp_path):
    """A RobotModel from a RobotWrapper has no urdf_path; its visual model is drawn, and the
    page is the one of the same arm loaded from the URDF, byte for byte."""
    urdf = _ur5_urdf()
    wrapper = pin.RobotWrapper.BuildFromURDF(str(urdf), package_dirs=[str(p) for p in urdf.parents])
    from_wrapper = RobotModel(wrapper, tool_frame="tool0")
    assert from_wrapper.urdf_path is None
    res = _fabricated(6)
    page = export_html(res, tmp_path / "wrapper.html", from_wrapper).read_text()
    reference = export_html(
        res, tmp_path / "urdf.html", RobotModel(urdf, tool_frame="tool0")
    ).read_text()
    assert page == reference
    # Every visual of the wrapper is in the scene, with a mesh embedded.
    window, _ = build_scene({"run": res}, from_wrapper)
    objects = _objects(window, "run")
    names = {obj.name for obj in wrapper.visual_model.geometryObjects}
    assert names <= set(objects)
    assert len(names) == wrapper.visual_model.ngeoms > 0
    assert any(g["type"] == "_meshfile" for o in objects.values() for g in o["geometries"])


def test_bare_pinocchio_model_is_drawn_as_a_stick_figure(tmp_path):
    """No geometry: a sphere at each joint and a stick from each joint to the next and to the
    tool, moving with forward kinematics."""
    model = pin.buildModelFromUrdf(str(_ur5_urdf()))
    arm = RobotModel(model, tool_frame="tool0")
    assert arm.visual_model is None
    res = _fabricated(6)
    window, built = build_scene({"run": res}, arm, fps=20)
    objects = _objects(window, "run")
    joints = [str(model.names[j]) for j in range(1, model.njoints)]
    assert {f"{j}_joint" for j in joints} <= set(objects)
    assert {f"{j}_link" for j in joints[1:]} | {"tool_link"} <= set(objects)
    kinds = {o["geometries"][0]["type"] for name, o in objects.items() if name.endswith("_link")}
    assert kinds == {"CylinderGeometry"}

    tracks = _tracks(window)
    q = res.q[built["frames"]["run"]]
    data = arm.model.createData()
    for k, joint in enumerate(joints, 1):
        expected = []
        for qi in q:
            pin.forwardKinematics(arm.model, data, qi)
            expected.append(data.oMi[k].translation.copy())
        pos = tracks[f"meshcat/armfuzzy/run/{joint}_joint"]["position"]
        np.testing.assert_allclose(pos, expected, atol=1e-9)
    # The tool stick's centre lies halfway between the last joint and the tool frame.
    last = []
    for qi in q:
        pin.forwardKinematics(arm.model, data, qi)
        last.append(data.oMi[arm.model.njoints - 1].translation.copy())
    centre = 0.5 * (np.array(last) + arm.tool_position(q))
    np.testing.assert_allclose(
        tracks["meshcat/armfuzzy/run/tool_link"]["position"], centre, atol=1e-9
    )
    page = export_html(res, tmp_path / "bare.html", arm).read_text()
    payloads = re.findall(r'fetch\("data:application/octet-binary;base64,([^"]*)"\)', page)
    paths = {umsgpack.unpackb(base64.b64decode(p))["path"] for p in payloads}
    assert "/meshcat/armfuzzy/run/tool_link" in paths
    assert {f"/meshcat/armfuzzy/run/{j}_joint" for j in joints} <= paths


def test_sticks_take_each_run_colour(tmp_path):
    arm = RobotModel(pin.buildModelFromUrdf(str(default_urdf_path())))
    runs = {"smc": _fabricated(3), "afsmc": _fabricated(3)}
    window, _ = build_scene(runs, arm)
    for run, colour in (("smc", 0xD62728), ("afsmc", 0x2CA02C)):
        objects = _objects(window, run)
        sticks = [o for name, o in objects.items() if name.endswith("_link")]
        assert len(sticks) == 3  # joint2, joint3 and the tool (joint1 sits on the base origin)
        assert all(o["materials"][0]["color"] == colour for o in sticks)


def test_urdf_without_visuals_is_drawn_as_a_stick_figure(tmp_path):
    text = re.sub(r"<visual>.*?</visual>", "", default_urdf_path().read_text(), flags=re.S)
    assert "<visual" not in text
    path = tmp_path / "novisual.urdf"
    path.write_text(text)
    arm = RobotModel(path)
    assert arm.visual_model is not None and arm.visual_model.ngeoms == 0
    window, _ = build_scene({"run": _fabricated(3)}, arm)
    assert "tool_link" in _objects(window, "run")


def test_joint_count_mismatch_names_a_pinocchio_model():
    arm = RobotModel(pin.buildModelFromUrdf(str(_ur5_urdf())), tool_frame="tool0")
    with pytest.raises(InputError, match="has 3 joints but the model pinocchio.Model 'ur5' has 6"):
        build_scene({"run": _fabricated(3)}, arm)

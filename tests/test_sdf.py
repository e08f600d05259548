"""mn.read_sdf_world: Gazebo SDF worlds as planar obstacle sets (issue 21, Build 1)."""

from __future__ import annotations

import math
import pathlib
import re
import sys

import numpy as np
import pytest

import mininav as mn

BARN = pathlib.Path(__file__).parent / "data" / "barn" / "BARN"

GROUND = """
    <model name='ground_plane'>
      <static>1</static>
      <link name='link'>
        <collision name='collision'>
          <geometry><plane><normal>0 0 1</normal><size>100 100</size></plane></geometry>
        </collision>
      </link>
    </model>"""


def world(body: str, ground: bool = True) -> str:
    return f"<sdf version='1.6'><world name='default'>{GROUND if ground else ''}{body}</world></sdf>"


def model(name, pose, geometry, static=True, link_pose="", col_pose="") -> str:
    return f"""
    <model name='{name}'>
      <static>{1 if static else 0}</static>
      <pose>{pose}</pose>
      <link name='link'>{f"<pose>{link_pose}</pose>" if link_pose else ""}
        <collision name='collision'>{f"<pose>{col_pose}</pose>" if col_pose else ""}
          <geometry>{geometry}</geometry>
        </collision>
        <visual name='visual'><geometry><sphere><radius>9</radius></sphere></geometry></visual>
      </link>
    </model>"""


def write(tmp_path, text: str, name: str = "w.world") -> pathlib.Path:
    f = tmp_path / name
    f.write_text(text)
    return f


def corners(poly) -> set:
    return {tuple(np.round(v, 9)) for v in np.asarray(poly)}


def test_cylinders_are_exact_circles_and_the_ground_plane_is_ignored(tmp_path):
    cyl = "<cylinder><radius>0.075</radius><length>1</length></cylinder>"
    f = write(tmp_path, world(model("a", "1 2 0 0 0 0", cyl) + model("b", "-3 0.5 0.4 0 0 1.2", cyl)))
    obs = mn.read_sdf_world(f)
    assert isinstance(obs, mn.Circles) and len(obs) == 2
    np.testing.assert_allclose(obs.centers, [[1, 2], [-3, 0.5]])
    np.testing.assert_allclose(obs.radii, 0.075)
    # the exact distance: 1 m east of the first cylinder's axis
    assert obs.distance(np.array([2.0, 2.0])) == pytest.approx(1.0 - 0.075, rel=1e-12)
    # the visual geometry (a sphere of radius 9) is not an obstacle
    assert obs.distance(np.array([1.0, 2.5])) > 0


def test_a_rotated_box_is_its_rectangle(tmp_path):
    box = "<box><size>2 1 3</size></box>"
    f = write(tmp_path, world(model("box", "5 1 1.5 0 0 0.5235987755982988", box)))
    obs = mn.read_sdf_world(f)
    assert isinstance(obs, mn.Polygons) and len(obs) == 1
    c, s = math.cos(math.pi / 6), math.sin(math.pi / 6)
    want = {(5 + c * a - s * b, 1 + s * a + c * b) for a in (-1, 1) for b in (-0.5, 0.5)}
    assert corners(obs.polygons[0]) == {tuple(np.round(v, 9)) for v in want}
    assert obs.distance(np.array([5.0, 1.0])) < 0  # inside
    # along the box's long axis, 1 m past its end
    assert obs.distance(np.array([5 + 2 * c, 1 + 2 * s])) == pytest.approx(1.0, rel=1e-9)


def test_model_link_and_collision_poses_compose_with_yaw(tmp_path):
    # model at (1, 0) turned 90 deg; link 1 m ahead of it (so at (1, 1)), turned 90 deg more;
    # the collision 1 m ahead of the link (so at (0, 1)), a 2 x 0.5 box turned 180 deg in all.
    box = "<box><size>2 0.5 1</size></box>"
    half = math.pi / 2
    f = write(
        tmp_path,
        world(model("m", f"1 0 0 0 0 {half}", box, link_pose=f"1 0 0 0 0 {half}", col_pose="1 0 0 0 0 0")),
    )
    (poly,) = mn.read_sdf_world(f).polygons
    assert corners(poly) == {(-1.0, 0.75), (-1.0, 1.25), (1.0, 0.75), (1.0, 1.25)}


def test_nested_models_compose_and_inherit_static(tmp_path):
    inner = model("inner", "0 2 0 0 0 0", "<sphere><radius>0.5</radius></sphere>", static=False)
    outer = f"""<model name='outer'><static>true</static><pose>10 0 0 0 0 {math.pi}</pose>{inner}</model>"""
    obs = mn.read_sdf_world(write(tmp_path, world(outer)))
    np.testing.assert_allclose(obs.centers, [[10.0, -2.0]], atol=1e-12)
    np.testing.assert_allclose(obs.radii, [0.5])


def test_degrees_and_quaternion_poses(tmp_path):
    cyl = "<cylinder><radius>0.2</radius><length>1</length></cylinder>"
    body = f"""<model name='m'><static>1</static><pose degrees='true'>0 0 0 0 0 90</pose>
      <link name='l'><pose>1 0 0 0 0 0</pose>
      <collision name='c'><geometry>{cyl}</geometry></collision></link>
      <link name='k'><pose rotation_format='quat_xyzw'>2 0 0 0 0 0.7071067811865476 0.7071067811865476</pose>
      <collision name='c'><pose>1 0 0 0 0 0</pose><geometry>{cyl}</geometry></collision></link></model>"""
    obs = mn.read_sdf_world(write(tmp_path, world(body)))
    # l sits at R(90 deg) (1, 0) = (0, 1); k's link at R(90 deg) (2, 0) = (0, 2), heading 90 + 90 deg
    # (its quaternion is a yaw of 90 deg), so its collision, 1 m ahead of it, is at (-1, 2).
    np.testing.assert_allclose(obs.centers, [[0.0, 1.0], [-1.0, 2.0]], atol=1e-12)


def test_mixed_kinds_give_a_union(tmp_path):
    body = model("c", "0 0 0 0 0 0", "<cylinder><radius>0.3</radius><length>1</length></cylinder>") + model(
        "b", "3 0 0 0 0 0", "<box><size>1 1 1</size></box>"
    )
    obs = mn.read_sdf_world(write(tmp_path, world(body)))
    assert isinstance(obs, mn.Union) and len(obs) == 2
    assert {type(p) for p in obs.parts} == {mn.Circles, mn.Polygons}
    assert obs.distance(np.array([1.5, 0.0])) == pytest.approx(1.0, rel=1e-9)  # 1 m from both


def test_a_tilted_box_is_its_exact_shadow(tmp_path):
    # a 1 x 1 x 1 cube rolled by 45 deg about x: its shadow is 1 wide in x and sqrt(2) in y
    f = write(tmp_path, world(model("b", f"0 0 2 {math.pi / 4} 0 0", "<box><size>1 1 1</size></box>")))
    (poly,) = mn.read_sdf_world(f).polygons
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    np.testing.assert_allclose(hi - lo, [1.0, math.sqrt(2.0)], rtol=1e-9)


def test_dynamic_models_and_planes_are_not_obstacles(tmp_path):
    body = model("ball", "0 0 0 0 0 0", "<sphere><radius>1</radius></sphere>", static=False)
    f = write(tmp_path, world(body))
    with pytest.raises(mn.InvalidArgumentError, match=r"w\.world: <world> has no static collision geometry"):
        mn.read_sdf_world(f)


def test_malformed_xml_names_the_file(tmp_path):
    f = write(tmp_path, "<sdf><world><model name='a'></world></sdf>", "bad.world")
    with pytest.raises(mn.InvalidArgumentError, match=r"bad\.world: malformed XML.*line 1"):
        mn.read_sdf_world(f)


def test_without_defusedxml_the_error_names_the_extra(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "defusedxml", None)
    f = write(tmp_path, world(model("b", "0 0 0 0 0 0", "<box><size>1 1 1</size></box>")))
    with pytest.raises(mn.ExtraNotInstalledError, match=r"pip install 'mininav\[maps\]'"):
        mn.read_sdf_world(f)


def test_no_world_element(tmp_path):
    f = write(tmp_path, "<sdf version='1.6'><model name='a'/></sdf>")
    with pytest.raises(mn.InvalidArgumentError, match=r"no <world> element under <sdf>"):
        mn.read_sdf_world(f)


def test_a_missing_file_is_a_map_file_error(tmp_path):
    with pytest.raises(mn.MapFileError, match=r"SDF world not found: .*nowhere\.world") as info:
        mn.read_sdf_world(tmp_path / "nowhere.world")
    assert isinstance(info.value, FileNotFoundError)


def test_an_entity_bomb_is_refused(tmp_path):
    bomb = (
        "<?xml version='1.0'?><!DOCTYPE sdf [<!ENTITY a 'aaaaaaaaaa'>"
        + "".join(f"<!ENTITY {chr(98 + k)} '{('&' + chr(97 + k) + ';') * 10}'>" for k in range(8))
        + "]><sdf><world name='w'><model name='&i;'/></world></sdf>"
    )
    f = write(tmp_path, bomb, "bomb.world")
    with pytest.raises(mn.InvalidArgumentError, match=r"bomb\.world: refused to parse: .*entities"):
        mn.read_sdf_world(f)


def test_an_external_entity_is_refused(tmp_path):
    (tmp_path / "secret.txt").write_text("1 2 0 0 0 0")
    text = (
        "<?xml version='1.0'?><!DOCTYPE sdf [<!ENTITY x SYSTEM 'secret.txt'>]>"
        "<sdf><world name='w'><model name='a'><pose>&x;</pose></model></world></sdf>"
    )
    with pytest.raises(mn.InvalidArgumentError, match=r"refused to parse"):
        mn.read_sdf_world(write(tmp_path, text))


def test_an_unresolvable_include_names_the_uri_and_the_file(tmp_path):
    body = "<include><uri>model://no_such_model</uri><pose>1 2 0 0 0 0</pose></include>"
    f = write(tmp_path, world(body), "inc.world")
    with pytest.raises(
        mn.InvalidArgumentError, match=r"<include> in .*inc\.world: cannot resolve <uri>model://no_such_model"
    ):
        mn.read_sdf_world(f)
    web = write(tmp_path, world("<include><uri>https://fuel.example/models/x</uri></include>"), "web.world")
    with pytest.raises(mn.InvalidArgumentError, match=r"only model://, file:// and relative URIs"):
        mn.read_sdf_world(web)


def test_an_include_is_resolved_with_its_pose_and_static(tmp_path):
    folder = tmp_path / "models" / "post"
    folder.mkdir(parents=True)
    (folder / "model.config").write_text("<model><name>post</name><sdf version='1.6'>post.sdf</sdf></model>")
    (folder / "post.sdf").write_text(
        "<sdf version='1.6'>" + model("post", "100 100 0 0 0 0", "<cylinder><radius>0.1</radius>"
        "<length>1</length></cylinder>", static=False, col_pose="1 0 0 0 0 0") + "</sdf>"
    )  # fmt: skip
    body = (
        "<include><uri>model://post</uri><static>true</static><pose>0 0 0 0 0 1.5707963267948966</pose>"
        "</include><include><uri>model://post</uri></include>"
    )
    obs = mn.read_sdf_world(write(tmp_path, world(body)))
    # the first include: its pose replaces the model's, static by the include; the second stays dynamic
    np.testing.assert_allclose(obs.centers, [[0.0, 1.0]], atol=1e-12)
    # found through model_path= as well, from a world elsewhere
    other = tmp_path / "elsewhere"
    other.mkdir()
    obs2 = mn.read_sdf_world(write(other, world(body)), model_path=tmp_path / "models")
    np.testing.assert_allclose(obs2.centers, obs.centers)


def test_unsupported_geometry_raises_or_is_skipped_with_a_warning(tmp_path):
    body = model("m", "0 0 0 0 0 0", "<mesh><uri>model://x/mesh.dae</uri></mesh>") + model(
        "c", "1 0 0 0 0 0", "<cylinder><radius>0.1</radius><length>1</length></cylinder>"
    )
    f = write(tmp_path, world(body))
    with pytest.raises(
        mn.InvalidArgumentError, match=r"<mesh> of <collision name='collision'>.*unsupported='skip'"
    ):
        mn.read_sdf_world(f)
    with pytest.warns(mn.MininavWarning, match=r"left out 1 shape\(s\).*<mesh>"):
        obs = mn.read_sdf_world(f, unsupported="skip")
    assert len(obs) == 1
    with pytest.raises(mn.InvalidArgumentError, match=r"unsupported must be 'error' or 'skip'"):
        mn.read_sdf_world(f, unsupported="ignore")


@pytest.mark.parametrize(
    ("geometry", "pose", "message"),
    [
        ("<cylinder><radius>0.1</radius><length>1</length></cylinder>", "0 0 0 0.3 0 0", "is tilted"),
        ("<cylinder><length>1</length></cylinder>", "0 0 0 0 0 0", "has no <radius>"),
        ("<cylinder><radius>-1</radius><length>1</length></cylinder>", "0 0 0 0 0 0", "must be > 0"),
        ("<box><size>1 1</size></box>", "0 0 0 0 0 0", "expected 3 finite numbers"),
        ("<sphere><radius>1</radius></sphere>", "0 0 nan 0 0 0", "expected 6 or 3 finite numbers"),
        ("<plane><normal>1 0 0</normal></plane>", "0 0 0 0 0 0", "not horizontal"),
        ("<torus/>", "0 0 0 0 0 0", "unknown geometry <torus>"),
    ],
)
def test_bad_shapes_and_poses_name_the_element(tmp_path, geometry, pose, message):
    with pytest.raises(mn.InvalidArgumentError, match=re.escape(message)):
        mn.read_sdf_world(write(tmp_path, world(model("m", pose, geometry))))


def test_a_pose_relative_to_a_named_frame_is_refused(tmp_path):
    body = "<model name='m'><static>1</static><pose relative_to='other'>0 0 0 0 0 0</pose></model>"
    with pytest.raises(mn.InvalidArgumentError, match=r"relative to the frame 'other' is not supported"):
        mn.read_sdf_world(write(tmp_path, world(body)))


def test_polyline_gives_its_polygon(tmp_path):
    line = "<polyline><point>0 0</point><point>2 0</point><point>2 1</point><height>1</height></polyline>"
    (poly,) = mn.read_sdf_world(write(tmp_path, world(model("p", "1 1 0 0 0 0", line)))).polygons
    assert corners(poly) == {(1.0, 1.0), (3.0, 1.0), (3.0, 2.0)}


@pytest.mark.parametrize("index", [1, 2, 8])
def test_barn_worlds(index):
    text = (BARN / f"world_{index}.world").read_text()
    n_models = len(re.findall(r"<model name='unit_cylinder_\d+'>", text.split("<state")[0]))
    obs = mn.read_sdf_world(BARN / f"world_{index}.world")
    assert isinstance(obs, mn.Circles)
    assert len(obs) == n_models > 100
    np.testing.assert_allclose(obs.radii, 0.075)
    lo, hi = obs.centers.min(axis=0), obs.centers.max(axis=0)
    assert lo[0] >= -4.5 and hi[0] <= 0.0 and lo[1] >= 0.0 and hi[1] <= 10.0
    # the start and the goal of BARN's task are free
    assert obs.distance(np.array([-2.25, 3.0])) > 1.0
    assert obs.distance(np.array([-2.25, 13.0])) > 3.0

"""`spacetime.robot` gives the trajectory `spacetime robot` writes, bit for
bit, in every format."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest

import spacetime


@pytest.fixture(scope="module")
def robot_and_clip(g1, walk):
    return spacetime.Robot(g1), spacetime.read_bvh(walk)


@pytest.mark.parametrize("ext", ["csv", "json", "npz", "bvh"])
def test_robot_files_as_the_cli(cli, g1, walk, tmp_path, robot_and_clip, ext):
    out = tmp_path / f"cli.{ext}"
    p = cli.run("robot", walk, "--urdf", g1, "-o", out, "--json")
    report = json.loads(p.stdout)
    robot, clip = robot_and_clip
    motion, r = spacetime.robot(clip, robot)
    mine = tmp_path / f"py.{ext}"
    motion.write(mine)
    assert mine.read_bytes() == out.read_bytes()
    for k in ("frames", "fps", "joints", "fit", "quality"):
        assert r[k] == report[k], k
    if ext == "csv":
        assert motion.to_csv() == out.read_text()
    if ext == "json":
        assert motion.to_json() == out.read_text()
    if ext == "npz":
        assert motion.to_npz() == out.read_bytes()
        z = np.load(io.BytesIO(motion.to_npz()))
        assert np.array_equal(z["root_pos"], motion.root_pos)
        assert np.array_equal(z["root_rot"], motion.root_rot)
        assert np.array_equal(z["dof_pos"], motion.dof_pos)
        assert list(z["joint_names"]) == motion.joint_names == robot.joint_names
        assert float(z["fps"]) == motion.fps
    if ext == "bvh":
        assert motion.to_clip().to_bvh() == out.read_text()


def test_robot_options_and_a_path_as_the_cli(cli, g1, walk, tmp_path):
    out = tmp_path / "cli.csv"
    cli.run("robot", walk, "--urdf", g1, "-o", out, "--fps", "30", "--ground", "0.1",
            "--levels", "3")
    clip = spacetime.read_bvh(walk)
    motion, r = spacetime.robot(clip, g1, fps=30, ground=0.1, levels=3)
    assert motion.to_csv() == out.read_text()
    assert motion.fps == 30 and len(motion) == r["frames"]
    assert motion.root_pos.shape == (len(motion), 3)
    assert motion.root_rot.shape == (len(motion), 4)
    assert motion.dof_pos.shape == (len(motion), 29)


def test_robot_per_frame_and_map_as_the_cli(cli, g1, walk, tmp_path):
    map_path = tmp_path / "map.json"
    map_path.write_text(cli.run("robot", "--urdf", g1, "--print-map").stdout)
    robot = spacetime.Robot(g1, map=map_path)
    assert robot.map() == json.loads(map_path.read_text())
    assert spacetime.Robot(g1, map=robot.map()).map() == robot.map()
    out = tmp_path / "cli.csv"
    cli.run("robot", walk, "--urdf", g1, "--map", map_path, "-o", out, "--per-frame")
    motion, r = spacetime.robot(spacetime.read_bvh(walk), g1, map=map_path, per_frame=True)
    assert motion.to_csv() == out.read_text()
    assert r["fit"] is None


def test_robot_errors_as_the_cli(cli, g1, walk, tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/><joint name='j' type='revolute'>")
    message = cli.error("robot", walk, "--urdf", bad, "-o", tmp_path / "o.csv")
    with pytest.raises(ValueError) as e:
        spacetime.Robot(bad)
    assert str(e.value) == message
    message = cli.error("robot", walk, "--urdf", tmp_path / "none.urdf", "-o", tmp_path / "o.csv")
    with pytest.raises(FileNotFoundError) as e:
        spacetime.robot(spacetime.read_bvh(walk), tmp_path / "none.urdf")
    assert str(e.value) == message
    with pytest.raises(ValueError, match="the extension must be"):
        spacetime.robot(spacetime.read_bvh(walk), g1)[0].write(tmp_path / "x.txt")

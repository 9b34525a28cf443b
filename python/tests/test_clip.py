"""Reading clips and what a clip gives: the skeleton, positions, rotations,
contacts and its files, each against the command line."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

import spacetime

# Real clips of different rigs: CMU (MotionBuilder), ACCAD, Bandai (a still
# root carrying the walk on a child), assimp (toes).
REAL = [
    "cmu_mb_02_01_walk.bvh",
    "accad_f1_B09_walk_turn_left90.bvh",
    "bandai2_walk_normal_001.bvh",
    "assimp_boxing_toes.bvh",
]


def cli_positions(cli, path: Path) -> dict:
    return json.loads(cli.run("positions", path, "--json").stdout)["positions"]


def check_positions(cli, path: Path) -> None:
    with warnings.catch_warnings():
        # assimp_boxing_toes.bvh has a data line more than it declares.
        warnings.simplefilter("ignore", spacetime.SpacetimeWarning)
        clip = spacetime.read_bvh(path)
    expected = cli_positions(cli, path)
    names = clip.position_names(end_sites=True)
    got = clip.positions(end_sites=True)
    assert got.shape == (clip.frame_count, len(names), 3)
    assert len(expected) == clip.frame_count
    want = np.array([[expected[str(f)][n] for n in names] for f in range(clip.frame_count)])
    assert set(expected["0"]) == set(names)
    diff = np.abs(got - want).max()
    assert diff <= 1e-12, f"{path.name}: positions differ from the CLI's by {diff}"
    # Without End Sites: the joints' columns only.
    joints = clip.positions()
    assert joints.shape == (clip.frame_count, clip.joint_count, 3)
    cols = [names.index(n) for n in clip.names]
    assert np.array_equal(joints, got[:, cols, :])


def test_positions_equal_the_cli_on_the_example(cli, walk):
    check_positions(cli, walk)


@pytest.mark.parametrize("name", REAL)
def test_positions_equal_the_cli_on_real_clips(cli, mocap, name):
    check_positions(cli, mocap(name))


def test_selected_frames_as_the_cli(cli, walk):
    clip = spacetime.read_bvh(walk)
    spec = "0,10,-1,20..40"
    expected = json.loads(cli.run("positions", walk, "--json", "--frames", spec).stdout)[
        "positions"
    ]
    frames = [0, 10, clip.frame_count - 1, *range(20, 40)]
    assert sorted(map(int, expected)) == sorted(set(frames))
    names = clip.position_names(end_sites=True)
    for sel in (spec, frames, [0, 10, -1, *range(20, 40)]):
        got = clip.positions(sel, end_sites=True)
        want = np.array([[expected[str(f)][n] for n in names] for f in frames])
        assert np.abs(got - want).max() <= 1e-12
    assert np.array_equal(clip.positions(range(5, 9)), clip.positions()[5:9])
    with pytest.raises(ValueError, match="frames: invalid argument: frame 265 is outside the clip's 265 frames"):
        clip.positions([265])


def test_skeleton_as_cli_info(cli, mocap):
    path = mocap("cmu_mb_02_01_walk.bvh")
    info = json.loads(cli.run("info", path, "--json").stdout)
    clip = spacetime.read_bvh(path)
    assert clip.names == [j["name"] for j in info["joints"]]
    assert [None if p < 0 else clip.names[p] for p in clip.parents] == [
        j["parent"] for j in info["joints"]
    ]
    assert np.array_equal(clip.offsets, np.array([j["offset"] for j in info["joints"]]))
    assert clip.channels == [j["channels"] for j in info["joints"]]
    assert [None if e is None else list(e) for e in clip.end_sites] == [
        j["end_site"] for j in info["joints"]
    ]
    assert clip.frame_count == info["frames"] == len(clip)
    assert clip.frame_time == info["frame_time"]
    assert clip.fps == info["fps"]
    assert clip.duration == info["duration_seconds"]
    assert clip.height() == info["height"]
    assert clip.contacts() == info["contacts"]


def test_contacts_as_cli_info_on_the_example(cli, walk):
    info = json.loads(cli.run("info", walk, "--json").stdout)
    clip = spacetime.read_bvh(walk)
    assert clip.contacts() == info["contacts"]
    left = clip.contacts()["left"]
    assert [p["kind"] for p in left["points"]] == ["heel", "ball", "tip"]


def test_contacts_with_a_humanoid_override(cli, walk, tmp_path):
    clip = spacetime.read_bvh(walk)
    names = json.loads(cli.run("info", walk, "--print-humanoid").stdout)
    path = tmp_path / "map.json"
    path.write_text(json.dumps(names))
    assert clip.contacts(humanoid=names) == clip.contacts()
    assert clip.contacts(humanoid=path) == clip.contacts()
    with pytest.raises(ValueError, match="names joint 'NoSuchJoint', which the skeleton does not have"):
        clip.contacts(humanoid={"left_leg": ["NoSuchJoint", "LeftLeg", "LeftFoot"]})
    # No legs: no contacts.
    arm = spacetime.read_bvh(
        "HIERARCHY\nROOT A\n{\n OFFSET 0 0 0\n CHANNELS 3 Zrotation Xrotation Yrotation\n"
        " End Site\n {\n  OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0\n"
    )
    assert arm.contacts() is None


def test_rotations_are_unit_quaternions_that_rebuild_the_positions(walk):
    clip = spacetime.read_bvh(walk)
    local = clip.rotations()
    world = clip.rotations(world=True)
    assert local.shape == world.shape == (clip.frame_count, clip.joint_count, 4)
    assert np.allclose(np.linalg.norm(local, axis=2), 1.0, atol=1e-12)

    def mul(a, b):  # Hamilton product, (x, y, z, w)
        ax, ay, az, aw = np.moveaxis(a, -1, 0)
        bx, by, bz, bw = np.moveaxis(b, -1, 0)
        return np.stack(
            [
                aw * bx + ax * bw + ay * bz - az * by,
                aw * by - ax * bz + ay * bw + az * bx,
                aw * bz + ax * by - ay * bx + az * bw,
                aw * bw - ax * bx - ay * by - az * bz,
            ],
            axis=-1,
        )

    def rotate(q, v):
        qv = np.concatenate([v, np.zeros(v.shape[:-1] + (1,))], axis=-1)
        conj = q * np.array([-1, -1, -1, 1])
        return mul(mul(q, qv), conj)[..., :3]

    # R_world(i) = R_world(parent)·q_i and x_i = x_parent + R_parent·OFFSET_i
    # (ARCHITECTURE.md, Conventions).
    pos = clip.positions()
    for i, p in enumerate(clip.parents):
        if p < 0:
            assert np.allclose(world[:, i], local[:, i], atol=1e-12)
            assert np.allclose(pos[:, i], clip.root_positions(), atol=1e-9)
            continue
        assert np.allclose(np.abs(np.sum(world[:, i] * mul(world[:, p], local[:, i]), axis=1)), 1.0)
        offset = np.broadcast_to(clip.offsets[i], pos[:, i].shape)
        assert np.allclose(pos[:, i], pos[:, p] + rotate(world[:, p], offset), atol=1e-9)


def test_arrays_are_float64_c_contiguous_and_not_copied(walk):
    clip = spacetime.read_bvh(walk)
    for a in (clip.positions(), clip.rotations(), clip.offsets, clip.root_positions()):
        assert a.dtype == np.float64
        assert a.flags.c_contiguous and a.flags.writeable
        # The array wraps the buffer the Rust side wrote (its base is that
        # buffer's owner), it is not a copy of one.
        assert not a.flags.owndata and a.base is not None
        assert type(a.base).__name__ == "PySliceContainer"


def test_path_text_and_bytes_read_the_same(walk):
    a = spacetime.read_bvh(walk)
    b = spacetime.read_bvh(str(walk))
    c = spacetime.read_bvh(walk.read_text())
    d = spacetime.read_bvh(walk.read_bytes())
    assert a == b == c == d
    assert a.to_bvh() == walk.read_text()


def test_write_bvh_writes_what_the_cli_writes(cli, walk, tmp_path):
    clip = spacetime.read_bvh(walk)
    out = tmp_path / "copy.bvh"
    clip.write_bvh(out)
    cli.run("convert", walk, tmp_path / "cli.bvh")
    assert out.read_bytes() == (tmp_path / "cli.bvh").read_bytes()
    with pytest.raises(FileExistsError, match="pass overwrite=True"):
        clip.write_bvh(out, overwrite=False)
    clip.write_bvh(out, overwrite=True)


def test_slice_and_resample_as_cli_convert(cli, walk, tmp_path):
    clip = spacetime.read_bvh(walk)
    cli.run("convert", walk, tmp_path / "cut.bvh", "--frames", "100..200")
    assert clip.slice(100, 200).to_bvh() == (tmp_path / "cut.bvh").read_text()
    cli.run("convert", walk, tmp_path / "fps.bvh", "--fps", "30")
    assert clip.resample(30).to_bvh() == (tmp_path / "fps.bvh").read_text()
    assert clip.slice(-5).frame_count == 5
    with pytest.raises(ValueError, match="slice: "):
        clip.slice(10, 5)


@pytest.mark.parametrize(
    "ext,args",
    [("glb", []), ("gltf", []), ("glb", ["--mesh"]), ("glb", ["--unit", "m"])],
)
def test_gltf_as_cli_export(cli, walk, tmp_path, ext, args):
    clip = spacetime.read_bvh(walk)
    cli_out = tmp_path / f"cli.{ext}"
    cli.run("export", walk, cli_out, *args)
    mesh = "--mesh" in args
    unit = args[1] if "--unit" in args else None
    out = tmp_path / f"py.{ext}"
    clip.write_gltf(out, mesh=mesh, unit=unit)
    assert out.read_bytes() == cli_out.read_bytes()
    assert clip.to_gltf(binary=ext == "glb", mesh=mesh, unit=unit) == cli_out.read_bytes()
    with pytest.raises(ValueError, match="must be a .glb or a .gltf"):
        clip.write_gltf(tmp_path / "x.bvh")


def test_reader_warnings_are_python_warnings(walk):
    text = walk.read_text() + "0 " * 200 + "\n"
    with pytest.warns(spacetime.SpacetimeWarning, match="ignored"):
        clip = spacetime.read_bvh(text)
    assert clip.warnings and "ignored" in clip.warnings[0]
    with warnings.catch_warnings():
        warnings.simplefilter("error", spacetime.SpacetimeWarning)
        with pytest.raises(spacetime.SpacetimeWarning):
            spacetime.read_bvh(text)


def test_example_walk_as_cli_example(cli, tmp_path):
    for args, kwargs in [([], {}), (["--frames", "100", "--fps", "30"], {"frames": 100, "fps": 30})]:
        out = tmp_path / "e.bvh"
        cli.run("example", "-o", out, "--force", *args)
        assert spacetime.example_walk(**kwargs).to_bvh() == out.read_text()
    assert spacetime.example_walk(steps=14).frame_count > 400
    assert spacetime.example_walk(joints=40).joint_count == 40
    with pytest.raises(ValueError, match="joints=3: the figure has 21 joints"):
        spacetime.example_walk(joints=3)


def test_repr_and_help():
    clip = spacetime.example_walk()
    assert repr(clip) == "<spacetime.Clip: 21 joints, 265 frames at 60 fps>"
    for f in (spacetime.read_bvh, spacetime.retarget, spacetime.terrain, spacetime.edit,
              spacetime.morph, spacetime.transition, spacetime.robot, spacetime.Clip.positions):
        assert f.__doc__ and len(f.__doc__) > 100, f
        assert f.__text_signature__, f

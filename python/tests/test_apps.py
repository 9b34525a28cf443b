"""Every application gives what the command of the same name gives for the
same arguments: the same BVH text, bit for bit, and the same report."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import spacetime


def run_cli(cli, tmp_path: Path, command: str, *args: object) -> tuple[str, dict]:
    """Runs ``spacetime COMMAND ARGS -o OUT.bvh --json``; the output's text
    and the report."""
    out = tmp_path / f"{command}-cli.bvh"
    p = cli.run(command, *args, "-o", out, "--force", "--json")
    return out.read_text(), json.loads(p.stdout)


def same_fit(py: dict, cli: dict) -> None:
    """The reports' numbers agree (the timings aside)."""

    def strip(v):
        if isinstance(v, dict):
            return {k: strip(x) for k, x in v.items() if k not in ("seconds", "preprocessing_seconds")}
        if isinstance(v, list):
            return [strip(x) for x in v]
        return v

    assert strip(py) == strip(cli)


def test_retarget_scale_as_the_cli(cli, walk, tmp_path):
    text, report = run_cli(cli, tmp_path, "retarget", walk, "--scale", "legs=1.2,arms=0.9")
    clip = spacetime.read_bvh(walk)
    for scale in ({"legs": 1.2, "arms": 0.9}, "legs=1.2,arms=0.9"):
        out, r = spacetime.retarget(clip, scale=scale)
        assert out.to_bvh() == text
    for k in ("height", "source_height", "leg_ratio", "contacts", "pinned_frames",
              "constraints", "initial_max_error_percent", "matched", "unmatched_target"):
        assert r[k] == report[k], k
    same_fit(r["levels"], report["levels"])
    assert r["fit"]["levels"] == r["levels"]


def test_retarget_pins_and_levels_as_the_cli(cli, walk, tmp_path):
    text, _ = run_cli(
        cli, tmp_path, "retarget", walk, "--scale", "legs=0.9", "--pin-hands", "left:40..80",
        "--pin-hands=-60..-20", "--levels", "3", "--no-limits",
    )
    clip = spacetime.read_bvh(walk)
    n = clip.frame_count
    for pins in (["left:40..80", "-60..-20"], [("left", 40, 80), (n - 60, n - 20)],
                 [("left", range(40, 80).start, 80), range(n - 60, n - 20)]):
        out, r = spacetime.retarget(clip, scale={"legs": 0.9}, pin_hands=pins, levels=3, limits=False)
        assert out.to_bvh() == text, pins
        assert r["pinned_frames"] > 0


def test_retarget_to_another_rig_as_the_cli(cli, mocap, tmp_path):
    source = mocap("cmu_mb_02_01_walk.bvh")
    target = mocap("accad_f1_B09_walk_turn_left90.bvh")
    text, report = run_cli(cli, tmp_path, "retarget", source, "--target", target)
    clip = spacetime.read_bvh(source)
    for t in (target, str(target), spacetime.read_bvh(target)):
        out, r = spacetime.retarget(clip, target=t)
        assert out.to_bvh() == text
    assert r["matched"] == report["matched"]
    assert r["unmatched_target"] == report["unmatched_target"]


def test_retarget_mapping_as_the_cli(cli, walk, tmp_path):
    mapping = {"LeftHand": "LeftHand", "RightHand": "RightHand"}
    path = tmp_path / "map.json"
    path.write_text(json.dumps(mapping))
    text, _ = run_cli(cli, tmp_path, "retarget", walk, "--target", walk, "--map", path)
    clip = spacetime.read_bvh(walk)
    assert spacetime.retarget(clip, target=clip, mapping=mapping)[0].to_bvh() == text
    assert spacetime.retarget(clip, target=clip, mapping=path)[0].to_bvh() == text


@pytest.mark.parametrize(
    "args,kwargs",
    [
        ([], {}),
        (["--seed", "7", "--amplitude", "0.1"], {"seed": 7, "amplitude": 0.1}),
        (["--seed", "-3", "--amplitude", "0.05", "--levels", "2", "--coarsest-spacing", "8"],
         {"seed": -3, "amplitude": 0.05, "levels": 2, "coarsest_spacing": 8}),
        (["--doorway", "-50,100,50,200,150", "--max-tilt", "10", "--no-limits"],
         {"doorways": [(-50, 100, 50, 200, 150)], "max_tilt": 10, "limits": False}),
    ],
)
def test_terrain_as_the_cli(cli, walk, tmp_path, args, kwargs):
    text, report = run_cli(cli, tmp_path, "terrain", walk, *args)
    clip = spacetime.read_bvh(walk)
    out, r = spacetime.terrain(clip, **kwargs)
    assert out.to_bvh() == text
    for k in ("height", "ground", "contacts", "doorway_frames"):
        assert r[k] == report[k], k
    same_fit(r["fit"], report["fit"])


def test_terrain_doorway_text_and_scene_as_the_cli(cli, walk, tmp_path):
    scene = tmp_path / "scene.json"
    text, _ = run_cli(cli, tmp_path, "terrain", walk, "--doorway", "-50,100,50,200,150",
                      "--scene", scene)
    clip = spacetime.read_bvh(walk)
    out, r = spacetime.terrain(clip, doorways=["-50,100,50,200,150"], scene=True)
    assert out.to_bvh() == text
    assert r["scene"] == json.loads(scene.read_text())


def test_terrain_on_a_grid_as_the_cli(cli, walk, tmp_path):
    grid = tmp_path / "grid.csv"
    grid.write_text("\n".join(",".join(str((i * 7 + k * 3) % 5) for i in range(8)) for k in range(6)))
    text, _ = run_cli(cli, tmp_path, "terrain", walk, "--grid", grid, "--cell", "40",
                      "--height-scale", "2")
    clip = spacetime.read_bvh(walk)
    out, _ = spacetime.terrain(clip, grid=grid, cell=40, height_scale=2)
    assert out.to_bvh() == text


@pytest.mark.parametrize("name", ["cmu_mb_02_01_walk.bvh", "bandai2_walk_normal_001.bvh"])
def test_terrain_on_real_clips_as_the_cli(cli, mocap, tmp_path, name):
    path = mocap(name)
    text, _ = run_cli(cli, tmp_path, "terrain", path, "--seed", "7")
    out, _ = spacetime.terrain(spacetime.read_bvh(path), seed=7)
    assert out.to_bvh() == text


def test_morph_as_the_cli(cli, walk, tmp_path):
    text, report = run_cli(cli, tmp_path, "morph", walk, "--keys", "legs=0:1.0,100:1.5,200:0.8",
                           "--keys", "arms=0:1,264:0.7")
    clip = spacetime.read_bvh(walk)
    for keys in (
        {"legs": [(0, 1.0), (100, 1.5), (200, 0.8)], "arms": "0:1,264:0.7"},
        ["legs=0:1.0,100:1.5,200:0.8", "arms=0:1,264:0.7"],
    ):
        out, r = spacetime.morph(clip, keys)
        assert out.to_bvh() == text
    same_fit(r["fit"], report["fit"])


def test_transition_as_the_cli(cli, walk, tmp_path):
    b = tmp_path / "b.bvh"
    cli.run("example", "-o", b, "--frames", "400", "--fps", "50")
    text, report = run_cli(cli, tmp_path, "transition", walk, b, "--window", "40")
    out, r = spacetime.transition(spacetime.read_bvh(walk), spacetime.read_bvh(b), window=40)
    assert out.to_bvh() == text
    assert r["transition"] == report["transition"]
    same_fit(r["fit"], report["fit"])


def test_transition_of_real_clips_as_the_cli(cli, mocap, tmp_path):
    a = mocap("accad_f1_B09_walk_turn_left90.bvh")
    b = mocap("accad_f1_B15_walk_turn_around180.bvh")
    text, _ = run_cli(cli, tmp_path, "transition", a, b)
    out, _ = spacetime.transition(spacetime.read_bvh(a), spacetime.read_bvh(b))
    assert out.to_bvh() == text


CONSTRAINTS = {
    "coarsest_spacing": 16,
    "levels": 5,
    "constraints": [
        {"frames": [110, 130], "joint": "LeftHand", "offset": [0, 0, 5],
         "position": [40.0, 130.0, 250.0]},
        {"frame": 200, "joint": "Head", "below_height": 150},
    ],
}


def test_edit_as_the_cli(cli, walk, tmp_path):
    path = tmp_path / "c.json"
    path.write_text(json.dumps(CONSTRAINTS, indent=2))
    text, report = run_cli(cli, tmp_path, "edit", walk, "--constraints", path)
    clip = spacetime.read_bvh(walk)
    for c, kw in (
        (path, {}),
        (str(path), {}),
        (CONSTRAINTS, {}),
        (CONSTRAINTS["constraints"], {"levels": 5, "coarsest_spacing": 16}),
    ):
        out, r = spacetime.edit(clip, c, **kw)
        assert out.to_bvh() == text
    same_fit(r["fit"], report)


def test_edit_feet_and_no_limits_as_the_cli(cli, walk, tmp_path):
    spec = dict(CONSTRAINTS, feet={"hold": False})
    path = tmp_path / "c.json"
    path.write_text(json.dumps(spec))
    text, _ = run_cli(cli, tmp_path, "edit", walk, "--constraints", path, "--no-limits")
    clip = spacetime.read_bvh(walk)
    out, _ = spacetime.edit(clip, CONSTRAINTS["constraints"], levels=5, coarsest_spacing=16,
                            feet={"hold": False}, limits=False)
    assert out.to_bvh() == text


def test_humanoid_override_as_the_cli(cli, walk, tmp_path):
    names = json.loads(cli.run("info", walk, "--print-humanoid").stdout)
    names["left_leg"] = ["LeftUpLeg", "LeftLeg", "LeftFoot"]  # no toe
    path = tmp_path / "h.json"
    path.write_text(json.dumps(names))
    text, _ = run_cli(cli, tmp_path, "terrain", walk, "--humanoid", path)
    clip = spacetime.read_bvh(walk)
    assert spacetime.terrain(clip, humanoid=path)[0].to_bvh() == text
    assert spacetime.terrain(clip, humanoid=names)[0].to_bvh() == text


def test_outputs_written_by_python_equal_the_cli_files(cli, walk, tmp_path):
    text, _ = run_cli(cli, tmp_path, "terrain", walk, "--seed", "3")
    out, _ = spacetime.terrain(spacetime.read_bvh(walk), seed=3)
    out.write_bvh(tmp_path / "py.bvh")
    assert (tmp_path / "py.bvh").read_text() == text
    # And the clip reads back as the CLI's file does.
    assert spacetime.read_bvh(tmp_path / "py.bvh") == spacetime.read_bvh(text)


def test_steep_terrain_warns_as_the_cli(cli, walk, tmp_path):
    p = cli.run("terrain", walk, "--amplitude", "0.8", "-o", tmp_path / "x.bvh")
    assert "warning: --amplitude 0.8" in p.stderr
    assert "the planted feet's heights span" in p.stderr
    with pytest.warns(spacetime.SpacetimeWarning) as record:
        spacetime.terrain(spacetime.read_bvh(walk), amplitude=0.8)
    messages = [str(w.message) for w in record]
    assert messages[0].startswith("amplitude=0.8: control heights up to ±80 %")
    assert "the planted feet's heights span" in messages[1]

"""Bad input raises ValueError or OSError with the command line's message;
no panic crosses into Python."""

from __future__ import annotations

import json

import pytest

import spacetime


def test_a_malformed_file_names_line_and_column(cli, walk, tmp_path):
    bad = tmp_path / "bad.bvh"
    lines = walk.read_text().splitlines(keepends=True)
    k = next(i for i, l in enumerate(lines) if "OFFSET" in l and i > 3)
    lines[k] = lines[k].replace("OFFSET", "OFFSTE")
    bad.write_text("".join(lines))
    message = cli.error("info", bad)
    assert f"{bad}:{k + 1}:" in message
    with pytest.raises(ValueError) as e:
        spacetime.read_bvh(bad)
    assert str(e.value) == message
    with pytest.raises(ValueError) as e:
        spacetime.read_bvh("".join(lines))
    assert str(e.value) == message.replace(str(bad), "<input>")


def test_a_truncated_file(cli, walk, tmp_path):
    bad = tmp_path / "cut.bvh"
    bad.write_text(walk.read_text()[:-2000])
    with pytest.raises(ValueError) as e:
        spacetime.read_bvh(bad)
    assert str(e.value) == cli.error("info", bad)


def test_missing_and_unreadable_files_are_os_errors(cli, tmp_path):
    missing = tmp_path / "none.bvh"
    with pytest.raises(FileNotFoundError) as e:
        spacetime.read_bvh(missing)
    assert str(e.value) == cli.error("info", missing)
    assert e.value.errno == 2
    with pytest.raises(OSError) as e:
        spacetime.read_bvh(tmp_path)
    assert str(e.value) == cli.error("info", tmp_path)


def test_bad_arguments_have_the_cli_messages(cli, walk, tmp_path):
    clip = spacetime.read_bvh(walk)
    out = tmp_path / "o.bvh"
    cases = [
        (lambda: spacetime.retarget(clip, scale={"legz": 1.2}),
         ["retarget", walk, "--scale", "legz=1.2", "-o", out]),
        (lambda: spacetime.retarget(clip, scale="legs=x"),
         ["retarget", walk, "--scale", "legs=x", "-o", out]),
        (lambda: spacetime.morph(clip, {"legs": [(10, 1.0), (5, 1.2)]}),
         ["morph", walk, "--keys", "legs=10:1,5:1.2", "-o", out]),
        (lambda: spacetime.terrain(clip, doorways=["1,2,3"]),
         ["terrain", walk, "--doorway", "1,2,3", "-o", out]),
        (lambda: spacetime.transition(clip, spacetime.read_bvh(walk).slice(0, 20)),
         ["transition", walk, tmp_path / "short.bvh", "-o", out]),
    ]
    spacetime.read_bvh(walk).slice(0, 20).write_bvh(tmp_path / "short.bvh")
    for call, args in cases:
        message = cli.error(*args)
        with pytest.raises(ValueError) as e:
            call()
        # The command prefixes some library messages with the files it read.
        assert message.endswith(str(e.value)), (message, str(e.value))


def test_constraint_file_errors_name_the_file_line_and_column(cli, walk, tmp_path):
    path = tmp_path / "c.json"
    path.write_text('{"constraints": [\n  {"frame": 3, "joint": "Head" "below_height": 1}\n]}')
    message = cli.error("edit", walk, "--constraints", path, "-o", tmp_path / "o.bvh")
    assert f"{path}:2:" in message
    clip = spacetime.read_bvh(walk)
    with pytest.raises(ValueError) as e:
        spacetime.edit(clip, path)
    assert str(e.value) == message
    path.write_text(json.dumps({"constraints": [{"frame": 3, "joint": "Hed", "below_height": 1}]}))
    message = cli.error("edit", walk, "--constraints", path, "-o", tmp_path / "o.bvh")
    with pytest.raises(ValueError) as e:
        spacetime.edit(clip, path)
    assert str(e.value) == message
    with pytest.raises(ValueError) as e:
        spacetime.edit(clip, [{"frame": 3, "joint": "Hed", "below_height": 1}])
    assert str(e.value) == message.replace(str(path), "<constraints>")
    with pytest.raises(ValueError, match="levels is given both"):
        spacetime.edit(clip, {"levels": 3, "constraints": []}, levels=4)


def test_humanoid_file_errors_as_the_cli(cli, walk, tmp_path):
    path = tmp_path / "h.json"
    path.write_text('{"pelvis": "Hips",\n "lefft_leg": []}')
    message = cli.error("terrain", walk, "--humanoid", path, "-o", tmp_path / "o.bvh")
    with pytest.raises(ValueError) as e:
        spacetime.terrain(spacetime.read_bvh(walk), humanoid=path)
    assert str(e.value) == message
    with pytest.raises(FileNotFoundError) as e:
        spacetime.terrain(spacetime.read_bvh(walk), humanoid=tmp_path / "none.json")
    assert str(e.value) == cli.error(
        "terrain", walk, "--humanoid", tmp_path / "none.json", "-o", tmp_path / "o.bvh"
    )


def test_python_side_argument_errors():
    clip = spacetime.example_walk()
    with pytest.raises(ValueError, match="give target= or scale=, not both"):
        spacetime.retarget(clip, scale={"legs": 1.2}, target=clip)
    with pytest.raises(ValueError, match="give target=CLIP"):
        spacetime.retarget(clip)
    with pytest.raises(ValueError, match="levels=0: expected a number of levels from 1 to 30"):
        spacetime.terrain(clip, levels=0)
    with pytest.raises(ValueError, match="amplitude=-1 must be a non-negative number"):
        spacetime.terrain(clip, amplitude=-1)
    with pytest.raises(ValueError, match="seed=.*64 bits"):
        spacetime.terrain(clip, seed=2**70)
    with pytest.raises(ValueError, match="pin_hands: 'up' is not left or right"):
        spacetime.retarget(clip, scale={"legs": 1.1}, pin_hands=["up:0..10"])
    with pytest.raises(ValueError, match="pin_hands: invalid argument: frame range '10..10' is empty"):
        spacetime.retarget(clip, scale={"legs": 1.1}, pin_hands=["10..10"])
    with pytest.raises(TypeError, match="read_bvh: expected a path, BVH text or bytes"):
        spacetime.read_bvh(3)
    with pytest.raises(TypeError):
        spacetime.terrain("walk.bvh")


def test_a_panic_is_a_runtime_error_not_a_panic_exception():
    with pytest.raises(RuntimeError, match=r"internal error \(a bug; please report it\): panicked: boom"):
        spacetime._spacetime._panic("boom")
    # Ordinary `except Exception` catches it (PyO3's PanicException is a
    # BaseException).
    try:
        spacetime._spacetime._panic("boom")
    except Exception as e:  # noqa: BLE001
        assert isinstance(e, RuntimeError)

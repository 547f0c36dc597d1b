"""The command line's contract for paths and presets (issue #16): an output that cannot be
written fails first, with `flexlaunch: error: ...` and exit code 2, and leaves nothing behind."""

from __future__ import annotations

import os

import pytest

from flexlaunch_env.tools.cli import main


@pytest.fixture()
def a_file(tmp_path):
    path = tmp_path / "plain.txt"
    path.write_text("not a folder")
    return path


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["benchmark", "--quick", "--out", "{file}/sub"], "plain.txt is a file, not a folder"),
        (["benchmark", "--quick", "--json", "{tmp}"], "is a folder; give a file name"),
        (["benchmark", "--quick", "--rerun", "{file}/x.rrd"], "is a file, not a folder"),
        (["speed", "--json", "{file}/speed.json"], "is a file, not a folder"),
        (["view", "--out", "{tmp}"], "is a folder; give a file name"),
        (["montecarlo", "--controller", "pd", "--samples", "4", "--json", "{file}/m.json"], "is a file, not a folder"),
    ],
)
def test_an_unwritable_output_fails_before_any_work(tmp_path, a_file, capsys, monkeypatch, arguments, message):
    """Protects users from a traceback after a whole run (benchmark and speed used to fail only
    after running): the work itself is never started."""

    def no_work(*args, **kwargs):
        raise AssertionError("the run started before its outputs were checked")

    for target in (
        "baselines.runner.run_benchmark",
        "flexlaunch_env.tools.speed.run_speed",
        "flexlaunch_env.tools.view.record_controllers",
        "baselines.montecarlo.run_campaign",
    ):
        monkeypatch.setattr(target, no_work)
    filled = [part.format(file=a_file, tmp=tmp_path) for part in arguments]
    assert main(filled) == 2
    error = capsys.readouterr().err
    assert error.startswith("flexlaunch: error: ") and message in error


@pytest.mark.skipif(os.geteuid() == 0 if hasattr(os, "geteuid") else True, reason="root writes into read-only folders")
def test_a_read_only_folder_is_refused(tmp_path, capsys):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        assert main(["speed", "--json", str(folder / "speed.json")]) == 2
        assert "is not writable" in capsys.readouterr().err
    finally:
        folder.chmod(0o700)


def test_an_unknown_preset_writes_no_recording(tmp_path, capsys):
    """Protects a good recording: `view --preset fig99` used to write a 94 KB .rrd before its
    error, overwriting the file at --out."""
    out = tmp_path / "view.rrd"
    out.write_bytes(b"a good recording")
    assert main(["view", "--preset", "fig99", "--out", str(out)]) == 2
    assert "preset = 'fig99'" in capsys.readouterr().err
    assert out.read_bytes() == b"a good recording"

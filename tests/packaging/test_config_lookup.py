"""Config lookup: command line, then ./configs/ of the working directory, then packaged."""

from __future__ import annotations

from pathlib import Path

import pytest

import dockctl.host.cli
from dockctl.host.cli import main
from dockctl.host.configuration import (
    ConfigSource,
    find_config,
    init_configs,
    packaged_config_names,
)
from dockctl.host.configuration.files import forget_resolved_configs, resolved_configs
from dockctl.host.errors import ConfigError, InputError
from dockctl.host.executor.config import load_machine_config
from dockctl.host.planning.mechanism import load_mechanism

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = sorted(  # the configs and the point lists beside the measurement files
    p.relative_to(ROOT / "configs").as_posix() for p in (ROOT / "configs").rglob("*")
    if p.suffix in (".yaml", ".csv")
)


@pytest.fixture(autouse=True)
def _fresh(monkeypatch):
    monkeypatch.setattr(dockctl.host.cli, "entry_points", lambda group: [])
    forget_resolved_configs()
    yield
    forget_resolved_configs()


def test_every_shipped_config_is_packaged() -> None:
    assert sorted(packaged_config_names()) == SHIPPED
    assert {"mechanism.yaml", "machine.yaml", "virtual-drives.yaml", "scenarios/demo.yaml"} <= set(
        SHIPPED
    )


def test_packaged_default_from_an_empty_directory(tmp_path: Path) -> None:
    found = find_config("machine.yaml", cwd=tmp_path)
    assert found.source is ConfigSource.PACKAGED
    assert found.path.read_bytes() == (ROOT / "configs" / "machine.yaml").read_bytes()


def test_working_directory_beats_packaged_and_option_beats_both(tmp_path: Path) -> None:
    (tmp_path / "configs").mkdir()
    local = tmp_path / "configs" / "machine.yaml"
    local.write_text("# local\n")
    mine = tmp_path / "mine.yaml"
    mine.write_text("# mine\n")
    assert find_config("machine.yaml", cwd=tmp_path).path == local.resolve()
    assert find_config("machine.yaml", cwd=tmp_path).source is ConfigSource.WORKING_DIRECTORY
    given = find_config("machine.yaml", "mine.yaml", cwd=tmp_path)
    assert (given.path, given.source) == (mine.resolve(), ConfigSource.GIVEN)
    assert [c.name for c in resolved_configs()] == ["machine.yaml"]  # one entry per role


def test_a_relative_name_falls_back_to_the_packaged_file(tmp_path: Path) -> None:
    found = find_config("scenarios/demo.yaml", "configs/scenarios/demo.yaml", cwd=tmp_path)
    assert found.source is ConfigSource.PACKAGED
    assert found.path.name == "demo.yaml"


def test_found_nowhere_names_every_place(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as info:
        find_config("machine.yaml", "configs/nope.yaml", option="--machine", cwd=tmp_path)
    text = str(info.value)
    assert info.value.exit_code == 2 and "\n" not in text
    assert text.startswith("--machine configs/nope.yaml: no such file; searched ")
    assert str(tmp_path / "configs" / "nope.yaml") in text
    assert "packaged dockctl.configs/nope.yaml" in text
    with pytest.raises(ConfigError, match="/abs/none.yaml"):
        find_config("machine.yaml", "/abs/none.yaml", cwd=tmp_path)


def test_loaders_use_the_lookup(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    mech = load_mechanism()
    cfg = load_machine_config()
    assert mech.joints and cfg is not None
    assert [(c.name, c.source) for c in resolved_configs()] == [
        ("mechanism.yaml", ConfigSource.PACKAGED),
        ("machine.yaml", ConfigSource.PACKAGED),
    ]


def test_init_writes_copies_and_refuses_to_overwrite(tmp_path: Path) -> None:
    written = init_configs(tmp_path / "cfg")
    assert sorted(p.relative_to(tmp_path / "cfg").as_posix() for p in written) == SHIPPED
    for rel in SHIPPED:
        assert (tmp_path / "cfg" / rel).read_bytes() == (ROOT / "configs" / rel).read_bytes()
    (tmp_path / "cfg" / "machine.yaml").write_text("# edited\n")
    (tmp_path / "cfg" / "mechanism.yaml").unlink()
    with pytest.raises(InputError, match="refusing to overwrite"):
        init_configs(tmp_path / "cfg")
    assert not (tmp_path / "cfg" / "mechanism.yaml").exists()  # nothing written at all
    assert (tmp_path / "cfg" / "machine.yaml").read_text() == "# edited\n"


def test_cli_config_init_then_lookup_finds_the_copies(tmp_path: Path, monkeypatch, capsys) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["config", "init"]) == 0
    assert len(capsys.readouterr().out.splitlines()) == len(SHIPPED)
    assert find_config("mechanism.yaml").source is ConfigSource.WORKING_DIRECTORY
    assert main(["config", "init"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "refusing to overwrite" in err[0]


def test_version_and_help(capsys) -> None:
    from importlib.metadata import version

    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    assert capsys.readouterr().out.strip() == f"dockctl {version('dockctl')}"
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    assert "argparse" not in text and "sub-command" not in text
    for first in ("dockctl config init", "dockctl plan --scenario", "dockctl dock --goal"):
        assert first in text


def test_recording_names_the_configs_used(tmp_path: Path) -> None:
    from dockctl.host.recording import RecordingMetadata, open_recording, read_recording

    find_config("machine.yaml", cwd=tmp_path)
    with open_recording(tmp_path / "r.mcap", RecordingMetadata(verb="dock")):
        find_config("virtual-drives.yaml", cwd=tmp_path)  # read after the file was opened
    configs = read_recording(tmp_path / "r.mcap").metadata["configs"]
    assert set(configs) == {"machine.yaml", "virtual-drives.yaml"}
    assert configs["machine.yaml"].endswith("machine.yaml (packaged default)")

"""zenoh session flags (as in zenoh's examples) map onto the zenoh config; bad flags give a
one-line error; every service command has --help."""

from __future__ import annotations

import argparse
import json

import pytest

from hsmc.service.zconfig import ConfigError, add_zenoh_args, make_config


def _parse(*argv: str) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    add_zenoh_args(p)
    return p.parse_args(list(argv))


def _get(conf, key: str):  # noqa: ANN001, ANN202
    return json.loads(conf.get_json(key))


def test_flags_map_onto_config() -> None:
    conf = make_config(
        _parse(
            "-m",
            "client",
            "-e",
            "tcp/127.0.0.1:7000",
            "-e",
            "tcp/127.0.0.1:7001",
            "-l",
            "tcp/127.0.0.1:7002",
            "--no-multicast-scouting",
            "--cfg",
            "timestamping/enabled:true",
        )
    )
    assert _get(conf, "mode") == "client"
    assert _get(conf, "connect/endpoints") == ["tcp/127.0.0.1:7000", "tcp/127.0.0.1:7001"]
    assert _get(conf, "listen/endpoints") == ["tcp/127.0.0.1:7002"]
    assert _get(conf, "scouting/multicast/enabled") is False
    assert _get(conf, "timestamping/enabled") is True
    assert _get(make_config(_parse()), "mode") == "peer"


def test_config_file_and_zenoh_config_env(tmp_path, monkeypatch) -> None:
    f = tmp_path / "z.json5"
    f.write_text('{ mode: "client", connect: { endpoints: ["tcp/127.0.0.1:7447"] } }')
    assert _get(make_config(_parse("-c", str(f))), "mode") == "client"
    monkeypatch.setenv("ZENOH_CONFIG", str(f))
    conf = make_config(_parse("-l", "tcp/127.0.0.1:7448"))  # flags go on top of the file
    assert _get(conf, "mode") == "client"
    assert _get(conf, "listen/endpoints") == ["tcp/127.0.0.1:7448"]


@pytest.mark.parametrize("argv", [["--cfg", "no-colon"], ["--cfg", "bogus/key:1"]])
def test_bad_flags_raise_config_error(argv: list[str]) -> None:
    with pytest.raises(ConfigError):
        make_config(_parse(*argv))


@pytest.mark.parametrize("cmd", ["sim", "learn", "router", "demo", "record", "replay"])
def test_help(cmd: str, hsmc) -> None:
    out = hsmc(cmd, "--help")
    assert out.returncode == 0 and "usage" in out.stdout
    assert cmd == "demo" or "--connect" in out.stdout


def test_bad_cfg_on_the_command_line_is_one_line(hsmc) -> None:
    out = hsmc("sim", "--cfg", "bogus/key:1", "--steps", "1")
    assert out.returncode == 2
    assert "Traceback" not in out.stderr and "zenoh config" in out.stderr

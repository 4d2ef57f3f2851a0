"""The one boundary for user files: reading (encodings, OS errors) and atomic writing."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from dexskill.core.errors import ConfigError
from dexskill.core.io import (
    MAX_INPUT_BYTES,
    atomic_write,
    atomic_write_text,
    check_name,
    csv_rows,
    output_dir,
    output_file,
    read_bytes,
    read_text,
)


def test_a_byte_order_mark_is_not_part_of_the_first_field(tmp_path: Path) -> None:
    path = tmp_path / "bom.csv"
    path.write_bytes("\ufefftheta,psi\n1,2\n".encode())
    assert read_text(path).splitlines()[0] == "theta,psi"


def test_non_utf8_names_the_file_and_the_byte(tmp_path: Path) -> None:
    path = tmp_path / "latin.toml"
    path.write_bytes('name = "caf\xe9"\n'.encode("latin-1"))
    with pytest.raises(ConfigError) as info:
        read_text(path)
    message = str(info.value)
    assert str(path) in message and "UTF-8" in message and "\\xe9" in message


@pytest.mark.parametrize("kind", ["missing", "directory"])
def test_os_errors_on_reading_are_config_errors(tmp_path: Path, kind: str) -> None:
    path = tmp_path / "x.toml"
    if kind == "directory":
        path.mkdir()
    with pytest.raises(ConfigError, match=r"x\.toml"):
        read_text(path, what="scenario")


def test_a_file_over_the_limit_is_refused_naming_it(tmp_path: Path) -> None:
    path = tmp_path / "big.toml"
    path.write_bytes(b"#" * 1001)
    assert read_bytes(path, max_bytes=1001) == b"#" * 1001
    with pytest.raises(ConfigError, match=r"big\.toml: the TOML file is larger than 1000 bytes"):
        read_bytes(path, what="TOML file", max_bytes=1000)


def test_a_device_that_never_ends_is_refused_after_the_limit(tmp_path: Path) -> None:
    # /dev/zero reports size 0 and never ends: read whole, it filled the memory (or hung).
    path = tmp_path / "scenario.toml"
    path.symlink_to("/dev/zero")
    with pytest.raises(
        ConfigError, match=rf"scenario\.toml: the TOML file is larger than {MAX_INPUT_BYTES >> 20} MiB"
    ):
        read_text(path, what="TOML file")


def test_csv_rows_skip_comments_and_blank_lines() -> None:
    assert csv_rows("# a comment\n\na,b\n  # indented\n1,2\n", source="x.csv") == [["a", "b"], ["1", "2"]]


def test_a_cell_beyond_the_csv_field_limit_names_its_line() -> None:
    text = "# header next\na,b\n1,2\n" + "3," + "9" * 200_000 + "\n"
    with pytest.raises(ConfigError, match=r"^x\.csv: line 4 is not a CSV row: field larger than field limit"):
        csv_rows(text, source="x.csv")


@pytest.mark.parametrize("name", ["../x", "a/b", "", ".hidden", "-rf", "x" * 65, "é", "a b"])
def test_names_that_could_leave_their_folder_are_refused(name: str) -> None:
    with pytest.raises(ConfigError, match="not allowed"):
        check_name(name, what="user")


@pytest.mark.parametrize("name", ["alice", "user_2", "A.b-c", "x" * 64])
def test_ordinary_names_pass(name: str) -> None:
    assert check_name(name, what="user") == name


def test_output_file_refuses_a_directory_and_a_path_below_a_file(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("keep")
    with pytest.raises(ConfigError, match="is a directory"):
        output_file(tmp_path)
    with pytest.raises(ConfigError, match="not a folder"):
        output_file(blocker / "below.json")
    assert blocker.read_text() == "keep"
    assert output_file(tmp_path / "new" / "deep" / "a.json").parent.is_dir()


def test_output_dir_refuses_a_folder_holding_a_run_unless_overwrite(tmp_path: Path) -> None:
    (tmp_path / "metrics.json").write_text("{}")
    with pytest.raises(ConfigError, match="--overwrite"):
        output_dir(tmp_path, overwrite=False, holds=("metrics.json", "recording.h5"))
    assert output_dir(tmp_path, overwrite=True, holds=("metrics.json",)) == tmp_path
    assert output_dir(tmp_path / "fresh", overwrite=False, holds=("metrics.json",)).is_dir()


def test_a_failed_atomic_write_keeps_the_previous_file_and_leaves_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "metrics.json"
    target.write_text("previous")
    with pytest.raises(RuntimeError), atomic_write(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("crash in the middle")
    assert target.read_text() == "previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["metrics.json"]


def test_an_atomic_write_replaces_and_follows_the_umask(tmp_path: Path) -> None:
    target = tmp_path / "out.csv"
    target.write_text("old")
    atomic_write_text(target, "new\n")
    assert target.read_text() == "new\n"
    mask = os.umask(0)
    os.umask(mask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~mask


def test_a_folder_that_refuses_new_files_is_a_config_error(tmp_path: Path) -> None:
    # sysfs refuses new files even to root, which ignores permission bits elsewhere.
    target = Path("/sys/dexskill-metrics.json") if os.geteuid() == 0 else tmp_path / "ro" / "m.json"
    if os.geteuid() != 0:
        target.parent.mkdir(mode=0o500)
    with pytest.raises(ConfigError, match="permission denied"):
        atomic_write_text(target, "{}")


def test_output_file_refuses_a_file_the_command_reads_under_any_name(tmp_path: Path) -> None:
    source = tmp_path / "poses.csv"
    source.write_text("x\n")
    (tmp_path / "link.csv").symlink_to(source)
    for out in (source, tmp_path / "link.csv", tmp_path / "sub" / ".." / "poses.csv"):
        with pytest.raises(ConfigError, match=r"is the --input this command reads"):
            output_file(out, what="--output", reads={"--input": source, "--user": None})
    assert output_file(tmp_path / "q.csv", reads={"--input": source}) == tmp_path / "q.csv"
    assert source.read_text() == "x\n"

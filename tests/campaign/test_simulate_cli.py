"""``fieldkit campaign simulate`` as a user runs it: from a folder that holds a directory
named ``fieldkit`` (the folder above a clone), all or nothing, quiet without a terminal."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import pytest

from fieldkit.campaign import default_plan
from fieldkit.campaign.plan import write_plan
from fieldkit.control.registry import shipped_path
from fieldkit.core.errors import ControllerError
from tests.hostile import fieldkit_capped, run_capped

CONSOLE_SCRIPT = Path(sys.executable).with_name("fieldkit")


def tiny_plan(path: Path, controllers: tuple[str, ...] = ("passive", "bp-ts")) -> Path:
    """The default plan cut to 1 s runs of ``controllers``, no faults, written to ``path``."""
    p = default_plan()
    runs = dataclasses.replace(p.runs, controllers=controllers, duration_s=1.0, lead_in_s=0.5)
    write_plan(dataclasses.replace(p, runs=runs, faults=()), path)
    return path


def shadowing_cwd(root: Path, package: bool) -> Path:
    """A working directory holding a folder ``fieldkit``: empty (a namespace package to
    Python) or another, empty package of that name."""
    cwd = root / "cwd"
    (cwd / "fieldkit").mkdir(parents=True)
    if package:
        (cwd / "fieldkit" / "__init__.py").write_text("# not fieldkit\n")
    return cwd


@pytest.mark.parametrize(
    "how", ["python -m fieldkit, empty fieldkit/", "console script, other fieldkit package"]
)
def test_simulate_from_a_folder_holding_a_fieldkit_directory(tmp_path: Path, how: str) -> None:
    console = how.startswith("console")
    if console and not CONSOLE_SCRIPT.exists():
        pytest.skip(f"no console script beside {sys.executable}")
    cwd = shadowing_cwd(tmp_path, package=console)
    plan = tiny_plan(tmp_path / "tiny.toml")
    cli = ["campaign", "simulate", "--out", "c", "--seed", "3", "--runs", "1", "--plan", plan]
    # two runs in the default process pool: the workers import fieldkit too
    if console:
        res = run_capped([CONSOLE_SCRIPT, *cli], cwd=cwd, timeout_s=300)
    else:
        res = run_capped([sys.executable, "-m", "fieldkit", *cli], cwd=cwd, timeout_s=300)
    assert res.returncode == 0, res.stderr
    assert res.stderr == ""  # no terminal: no progress bar
    out = cwd / "c"
    assert sorted(p.name for p in out.iterdir()) == [
        "bp-ts-00.mcap", "campaign.toml", "manifest.json", "passive-00.mcap", "truth",
    ]  # fmt: skip
    assert sorted(p.name for p in cwd.iterdir()) == ["c", "fieldkit"]  # no temporaries


def test_a_failed_campaign_leaves_nothing(tmp_path: Path) -> None:
    # The passive run succeeds, the second controller's model file does not exist.
    plan = tiny_plan(tmp_path / "bad.toml", ("passive", str(tmp_path / "nope.json")))
    out = tmp_path / "c"
    res = fieldkit_capped(
        "campaign", "simulate", "--out", out, "--runs", "1", "--plan", plan, timeout_s=300
    )
    res.assert_clean_failure()
    assert res.returncode == 1
    assert "nope.json" in res.stderr
    assert f"nothing was written: {out} was not created" in res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


def test_a_failed_campaign_keeps_the_previous_one(tmp_path: Path) -> None:
    out = tmp_path / "c"
    out.mkdir()
    (out / "manifest.json").write_text("{}\n")
    (out / "README.md").write_text("notes\n")
    plan = tiny_plan(tmp_path / "bad.toml", (str(tmp_path / "nope.json"),))
    res = fieldkit_capped(
        "campaign", "simulate", "--out", out, "--runs", "1", "--plan", plan, timeout_s=300
    )
    assert res.returncode == 1
    assert f"nothing was written: {out} is as it was" in res.stderr
    assert sorted(p.name for p in out.iterdir()) == ["README.md", "manifest.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml", "c"]


def test_missing_shipped_controller_names_the_package() -> None:
    from fieldkit.core.data import PACKAGE_DIR

    with pytest.raises(ControllerError) as info:
        shipped_path("bp-ts", "no-such-actuator")
    text = str(info.value)
    assert f"no file {PACKAGE_DIR / 'data' / 'controllers'}" in text
    assert f"in the fieldkit package at {PACKAGE_DIR}" in text


def test_simulating_over_a_campaign_replaces_it_and_keeps_other_files(tmp_path: Path) -> None:
    from fieldkit.campaign.simulate import simulate_campaign

    out = tmp_path / "c"
    out.mkdir()
    for name in ("manifest.json", "campaign.toml", "passive-07.mcap", "README.md"):
        (out / name).write_text("old\n")
    (out / "notes").mkdir()
    plan = tiny_plan(tmp_path / "tiny.toml", ("passive",))
    summary = simulate_campaign(plan, out, 3, 1, workers=1, progress=False)
    assert summary.out_dir == out
    assert sorted(p.name for p in out.iterdir()) == [
        "README.md", "campaign.toml", "manifest.json", "notes", "passive-00.mcap", "truth",
    ]  # fmt: skip
    assert (out / "README.md").read_text() == "old\n"
    assert (out / "manifest.json").read_text() != "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c", "tiny.toml"]

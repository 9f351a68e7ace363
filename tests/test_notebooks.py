"""The notebooks 01-03 execute against copies of the committed sample campaign, and what they
print agrees with values computed here from the run store.

Each notebook runs in a fresh ``python3`` kernel (ipykernel from this venv) with the
campaign copied to ``tmp_path`` (the repository is never written to), a timeout per cell and
small study sizes (``FIELDKIT_NB_SEEDS``, ``FIELDKIT_NB_DURATION_S``). Checked beyond "no
cell raised": the RMS values and Table 6 rows a notebook prints equal RMS values computed
here with numpy from the stored runs, the improvement rates follow from them, the paper's
columns are the paper's numbers, the figures were drawn, and the committed notebooks carry
no outputs.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import re
import shutil
import sys
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

import nbformat
import numpy as np
import pytest
from nbclient import NotebookClient

from fieldkit.analysis.field import CONTROLLER_LABELS
from fieldkit.core.paper import PAPER_VALUES
from fieldkit.ingest import ingest_directory
from fieldkit.store import RunStore

REPO = Path(__file__).resolve().parents[1]
NOTEBOOKS = REPO / "notebooks"
SAMPLE = REPO / "recordings" / "sample"
NAMES = ("01_explore_one_run", "02_compare_controllers", "03_paper_tables")
CELL_TIMEOUT_S = 180  # one cell; the slowest (03's studies, 2 seeds x 10 s) takes ~5 s alone
BODY = ("body_acc", "pitch_acc", "roll_acc")
ENV = (
    "FIELDKIT_CAMPAIGN",
    "FIELDKIT_STORE",
    "FIELDKIT_RUN",
    "FIELDKIT_NB_SEEDS",
    "FIELDKIT_NB_DURATION_S",
    "FIELDKIT_NB_CONTROLLERS",
)
# Table text prints values with 3 decimals and rates with 1: half a last digit either way
VALUE_TOL = 0.5e-3
RATE_TOL = 0.05


# --- helpers ---------------------------------------------------------------------------
def read(name: str) -> nbformat.NotebookNode:
    """A committed notebook, as stored."""
    path = NOTEBOOKS / f"{name}.ipynb"
    nb: nbformat.NotebookNode = nbformat.read(path, as_version=4)  # type: ignore[no-untyped-call]
    return nb


def execute(name: str, monkeypatch: pytest.MonkeyPatch, **env: str) -> nbformat.NotebookNode:
    """Run ``notebooks/<name>.ipynb`` in a fresh kernel with ``env``; raises on a cell error."""
    for key in ENV:
        monkeypatch.delenv(key, raising=False)
    for key, value in env.items():
        monkeypatch.setenv(key, value)
    nb = read(name)
    client = NotebookClient(
        nb,
        timeout=CELL_TIMEOUT_S,
        kernel_name="python3",
        resources={"metadata": {"path": str(NOTEBOOKS)}},
    )
    client.execute()
    return nb


def outputs(nb: nbformat.NotebookNode) -> Iterator[nbformat.NotebookNode]:
    for cell in nb.cells:
        if cell.cell_type == "code":
            yield from cell.get("outputs", [])


def stdout(nb: nbformat.NotebookNode, cell: int | None = None) -> str:
    """Printed text of every code cell, or of the ``cell``-th code cell (negative: from the
    end)."""
    code = [c for c in nb.cells if c.cell_type == "code"]
    chosen = code if cell is None else [code[cell]]
    return "".join(
        o.text
        for c in chosen
        for o in c.get("outputs", [])
        if o.output_type == "stream" and o.name == "stdout"
    )


def check_clean(nb: nbformat.NotebookNode, min_figures: int) -> None:
    """No error output, no warning or traceback on stderr, at least ``min_figures`` PNGs."""
    outs = list(outputs(nb))
    assert not [o for o in outs if o.output_type == "error"]
    stderr = "".join(o.text for o in outs if o.output_type == "stream" and o.name == "stderr")
    assert "Warning" not in stderr
    assert "Traceback" not in stderr
    pngs = sum("image/png" in o.get("data", {}) for o in outs)
    assert pngs >= min_figures


def parse_table(text: str, title_prefix: str) -> dict[str, dict[str, float | None]]:
    """Rows of a :meth:`ComparisonTable.to_text` block whose title starts with
    ``title_prefix``: row label -> column heading -> value (None for ``-``)."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(title_prefix))
    header = re.split(r"\s{2,}", lines[start + 2].strip())
    rows: dict[str, dict[str, float | None]] = {}
    for line in lines[start + 3 :]:
        if not line.strip() or line.startswith(("paper:", "note:")):
            break
        cells = re.split(r"\s{2,}", line.strip())
        assert len(cells) == len(header), line
        rows[cells[0]] = {
            h: None if v == "-" else float(v) for h, v in zip(header[1:], cells[1:], strict=True)
        }
    return rows


def independent_rms(store: RunStore, run_id: str) -> dict[str, float]:
    """sqrt(mean(x^2)) over the finite samples, with numpy, from the stored Parquet run."""
    data = store.get(run_id).data
    out = {}
    for ch in BODY:
        x = data[ch].to_numpy(dtype=float)
        x = x[np.isfinite(x)]
        out[ch] = float(np.sqrt(np.mean(x * x)))
    return out


def column(row: dict[str, float | None], metric_label: str, what: str) -> float:
    """The cell of ``row`` whose heading starts with the metric label and ends with ``what``
    (``"fieldkit"``, ``"paper"``, ``"improvement [%] fieldkit"`` ...)."""
    found = [
        v
        for h, v in row.items()
        if h.startswith(metric_label)
        and h.endswith(what)
        and ("improvement" in what) == ("improvement" in h)
    ]
    assert len(found) == 1, (metric_label, what, list(row))
    assert found[0] is not None
    return float(found[0])


LABELS = {
    "body_acc": "Sprung mass acceleration",
    "pitch_acc": "Pitch angle acceleration",
    "roll_acc": "Roll angle acceleration",
}


def check_table6(text: str, store: RunStore, selected: dict[str, str]) -> None:
    """Table 6's fieldkit columns equal numpy RMS of the selected runs; rates follow."""
    rows = parse_table(text, "Table 6 - ")
    ref = {c: independent_rms(store, rid) for c, rid in selected.items()}
    for ctrl, values in ref.items():
        row = rows[CONTROLLER_LABELS[ctrl]]
        for ch, v in values.items():
            assert column(row, LABELS[ch], "fieldkit") == pytest.approx(v, abs=VALUE_TOL)
            assert column(row, LABELS[ch], "paper") == PAPER_VALUES["table6"].values[ctrl][ch]
            if ctrl != "passive":
                rate = (ref["passive"][ch] - v) / ref["passive"][ch] * 100.0
                got = column(row, LABELS[ch], "improvement [%] fieldkit")
                assert got == pytest.approx(rate, abs=RATE_TOL)


# --- fixtures --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def sample(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, RunStore]:
    """The committed sample copied to a temporary directory and ingested there."""
    root = tmp_path_factory.mktemp("notebooks")
    campaign = Path(shutil.copytree(SAMPLE, root / "sample"))
    store = RunStore(root / "store")
    report = ingest_directory(campaign, store, workers=1, progress=False)
    assert report.n_failed == 0
    return campaign, store


def env_for(sample: tuple[Path, RunStore]) -> dict[str, str]:
    campaign, store = sample
    return {"FIELDKIT_CAMPAIGN": str(campaign), "FIELDKIT_STORE": str(store.root)}


# --- tests -----------------------------------------------------------------------------
def _paths_module(monkeypatch: pytest.MonkeyPatch) -> ModuleType:
    spec = importlib.util.spec_from_file_location("_nb_paths", NOTEBOOKS / "_paths.py")
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "_nb_paths", module)  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def test_paths_from_environment(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """Relative paths are taken from the repository root; without FIELDKIT_STORE a campaign
    other than the demo gets a store outside the repository; a missing campaign is named."""
    paths = _paths_module(monkeypatch)
    for key in ENV:
        monkeypatch.delenv(key, raising=False)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("FIELDKIT_CAMPAIGN", "recordings/sample")
    data = paths.resolve()
    assert data.campaign_dir == SAMPLE
    assert data.campaign == "sample"
    assert REPO not in data.store_dir.parents
    assert paths.store_dir(SAMPLE) == data.store_dir  # the same store on every call
    monkeypatch.setenv("FIELDKIT_STORE", str(tmp_path / "s"))
    assert paths.resolve().store_dir == tmp_path / "s"
    monkeypatch.setenv("FIELDKIT_CAMPAIGN", str(tmp_path / "nowhere"))
    with pytest.raises(FileNotFoundError, match=r"nowhere does not exist; set FIELDKIT_CAMPAIGN"):
        paths.resolve()
    monkeypatch.setenv("FIELDKIT_NB_SEEDS", "3")
    assert paths.env_int("FIELDKIT_NB_SEEDS", 8) == 3
    assert paths.env_float("FIELDKIT_NB_DURATION_S", None) is None


@pytest.mark.parametrize("name", NAMES)
def test_committed_without_outputs(name: str) -> None:
    """Notebooks are committed cleared: no outputs, no execution counts, a python3 kernel."""
    nb = read(name)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code
    assert all(c.outputs == [] and c.execution_count is None for c in code)
    assert nb.metadata["kernelspec"]["name"] == "python3"
    assert nb.cells[0].cell_type == "markdown"  # the intro says what it answers


@pytest.mark.slow
def test_01_explore_one_run(sample: tuple[Path, RunStore], monkeypatch: pytest.MonkeyPatch) -> None:
    _, store = sample
    nb = execute(NAMES[0], monkeypatch, **env_for(sample))
    check_clean(nb, min_figures=4)
    last = stdout(nb, -1)
    run_id = re.search(r"^run (\S+)$", last, re.M)
    assert run_id is not None
    # the documented default: the first usable run of an active controller, in store order
    usable = store.runs(campaign="sample", usable_only=True)
    assert run_id.group(1) == next(m.run_id for m in usable if m.controller != "passive")
    ref = independent_rms(store, run_id.group(1))
    printed = {
        m.group(1): float(m.group(2))
        for m in re.finditer(r"^RMS (\w+) \[.*?\] = (\S+)$", last, re.M)
    }
    assert set(printed) == set(BODY)
    for ch in BODY:
        assert printed[ch] == pytest.approx(ref[ch], abs=5e-7)  # printed with 6 decimals
    # the sample is synthetic: its truth exists, so the observer's Er table is shown
    assert any("sprung_er_pct" in o.get("data", {}).get("text/plain", "") for o in outputs(nb))
    # every run's error flags are listed, the sample's three bad runs among them
    flagged = {m.run_id for m in store.runs(campaign="sample")} - {m.run_id for m in usable}
    assert len(flagged) == 3
    text = "".join(o.get("data", {}).get("text/plain", "") for o in outputs(nb))
    for rid in flagged:
        assert rid in text


def _selected(text: str) -> dict[str, str]:
    return dict(re.findall(r"^selected (\S+): (\S+)$", text, re.M))


@pytest.mark.slow
def test_02_compare_controllers_on_the_sample(
    sample: tuple[Path, RunStore], monkeypatch: pytest.MonkeyPatch
) -> None:
    _, store = sample
    nb = execute(NAMES[1], monkeypatch, **env_for(sample))
    check_clean(nb, min_figures=3)
    last = stdout(nb, -1)
    selected = _selected(last)
    assert set(selected) == {"passive", "bp-ts", "afsa-bp-ts"}
    # one usable run per controller in the sample: selection has no choice
    for ctrl, rid in selected.items():
        assert [m.run_id for m in store.runs(controller=ctrl, usable_only=True)] == [rid]
    check_table6(last, store, selected)
    assert "fewer than two valid runs per controller" in stdout(nb)


@pytest.fixture(scope="module")
def clean_campaign(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, RunStore]:
    """3 fault-free runs x 3 controllers x 8 s (the sample's plan without its faults), so
    the all-runs statistics exist."""
    from fieldkit.campaign.simulate import simulate_campaign
    from fieldkit.campaign.synth import SAMPLE_SEED, sample_plan

    root = tmp_path_factory.mktemp("clean")
    p = sample_plan()
    plan = dataclasses.replace(
        p,
        campaign=dataclasses.replace(p.campaign, name="clean"),
        runs=dataclasses.replace(p.runs, runs_per_controller=3),
        faults=(),
    )
    simulate_campaign(plan, root / "clean", SAMPLE_SEED, workers=1)
    store = RunStore(root / "store")
    assert ingest_directory(root / "clean", store, workers=1, progress=False).n_failed == 0
    return root / "clean", store


@pytest.mark.slow
def test_02_all_runs_statistics(
    clean_campaign: tuple[Path, RunStore], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Over every valid run, the printed mean improvements equal the improvement of the
    numpy means of the stored runs' RMS."""
    _, store = clean_campaign
    nb = execute(NAMES[1], monkeypatch, **env_for(clean_campaign))
    check_clean(nb, min_figures=3)
    text = stdout(nb)
    assert "fewer than two valid runs" not in text
    means = {
        ctrl: {
            ch: float(np.mean([independent_rms(store, m.run_id)[ch] for m in metas])) for ch in BODY
        }
        for ctrl in ("passive", "bp-ts", "afsa-bp-ts")
        if (metas := store.runs(controller=ctrl, usable_only=True))
    }
    assert all(len(store.runs(controller=c, usable_only=True)) == 3 for c in means)
    pattern = re.compile(
        r"^(\S+) against Passive suspension, mean RMS improvement over (\d+) valid runs: "
        r"sprung mass acceleration (-?\d+\.\d) % \(95% CI (-?\d+\.\d) to (-?\d+\.\d) %.*"
        r"pitch angle acceleration (-?\d+\.\d) %.*roll angle acceleration (-?\d+\.\d) %",
        re.M,
    )
    found = {m.group(1): m for m in pattern.finditer(text)}
    assert set(found) == {"BP&T-S", "AFSA-BP&T-S"}
    for ctrl in ("bp-ts", "afsa-bp-ts"):
        m = found[CONTROLLER_LABELS[ctrl]]
        assert int(m.group(2)) == 3
        rates = [float(m.group(i)) for i in (3, 6, 7)]
        for ch, got in zip(BODY, rates, strict=True):
            want = (means["passive"][ch] - means[ctrl][ch]) / means["passive"][ch] * 100.0
            assert got == pytest.approx(want, abs=RATE_TOL)
        low, high = float(m.group(4)), float(m.group(5))
        assert low <= rates[0] <= high  # the CI holds its estimate
    check_table6(stdout(nb, -1), store, _selected(stdout(nb, -1)))


@pytest.mark.slow
def test_03_paper_tables(sample: tuple[Path, RunStore], monkeypatch: pytest.MonkeyPatch) -> None:
    _, store = sample
    nb = execute(
        NAMES[2],
        monkeypatch,
        FIELDKIT_NB_SEEDS="2",
        FIELDKIT_NB_DURATION_S="10",
        **env_for(sample),
    )
    check_clean(nb, min_figures=0)
    last = stdout(nb, -1)
    assert "mean over road seeds [0, 1]" in last  # the seed parameter reached the study
    assert "RMS over 10 s" in last  # ... and the run length
    for key, prefix in (("table3", "Table 3 - "), ("table4", "Table 4 - ")):
        rows = parse_table(last, prefix)
        paper = PAPER_VALUES[key]
        assert set(rows) == {CONTROLLER_LABELS[c] for c in paper.values}
        base = rows[CONTROLLER_LABELS["passive"]]
        for ctrl, values in paper.values.items():
            row = rows[CONTROLLER_LABELS[ctrl]]
            for ch in BODY:
                assert column(row, LABELS[ch], "paper") == values[ch]
                v = column(row, LABELS[ch], "fieldkit")
                assert math.isfinite(v)
                assert v > 0
                if ctrl == "passive":
                    continue
                assert (
                    column(row, LABELS[ch], "improvement [%] paper")
                    == (paper.improvement_pct[ctrl][ch])
                )
                # the rate is computed from unrounded values: rounding both to 3 decimals
                # moves the implied rate by at most 100 * 0.0005 * (1/p + a/p^2)
                p = column(base, LABELS[ch], "fieldkit")
                implied = (p - v) / p * 100.0
                tol = 100.0 * VALUE_TOL * (1.0 / p + v / p**2) + RATE_TOL
                assert column(row, LABELS[ch], "improvement [%] fieldkit") == pytest.approx(
                    implied, abs=tol
                )
    usable = store.runs(campaign="sample", usable_only=True)
    check_table6(last, store, {m.controller: m.run_id for m in usable})

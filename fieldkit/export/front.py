"""Export a run, a controller's runs or a whole store: :func:`export_run`, :func:`export_store`."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

from fieldkit.core.errors import ParameterError, unknown_name
from fieldkit.core.run import Run
from fieldkit.export._common import ExportError, file_stem
from fieldkit.store.runstore import RunStore

Writer = Callable[[Run, Path], Path]


def _csv(run: Run, path: Path) -> Path:
    from fieldkit.export.csv import write_csv

    return write_csv(run, path)


def _parquet(run: Run, path: Path) -> Path:
    from fieldkit.export.parquet import write_parquet

    return write_parquet(run, path)


def _mf4(run: Run, path: Path) -> Path:
    from fieldkit.export.mdf import write_mdf4

    return write_mdf4(run, path)


def _tdms(run: Run, path: Path) -> Path:
    from fieldkit.export.tdms import write_tdms

    return write_tdms(run, path)


def _mcap(run: Run, path: Path) -> Path:
    from fieldkit.export.mcap import write_si_mcap

    return write_si_mcap(run, path)


@dataclass(frozen=True)
class Format:
    """One export format."""

    suffix: str
    """File name suffix of an exported run."""
    write: Writer
    """Writes a run to a path (atomically) and returns the path."""


FORMATS: Mapping[str, Format] = {
    "csv": Format(".csv", _csv),
    "parquet": Format(".parquet", _parquet),
    "mf4": Format(".mf4", _mf4),
    "tdms": Format(".tdms", _tdms),
    "mcap": Format(".mcap", _mcap),
}
"""Export formats by name (the ``--format`` choices of ``fieldkit export``)."""


def _format(fmt: str) -> Format:
    if fmt not in FORMATS:
        raise unknown_name("export format", fmt, list(FORMATS))
    return FORMATS[fmt]


def export_run(run: Run, fmt: str, path: str | Path) -> Path:
    """Write one run to ``path`` in format ``fmt`` (a key of :data:`FORMATS`); atomic.

    Raises
    ------
    ParameterError
        Unknown format.
    ExportError, OSError
        The file cannot be written.
    """
    return _format(fmt).write(run, Path(path))


def run_file_name(run_id: str, fmt: str) -> str:
    """The file name of a run in an export folder: ``demo_passive_07.mf4``."""
    return file_stem(run_id) + _format(fmt).suffix


def select_runs(
    store: RunStore, *, run_id: str | None = None, controller: str | None = None
) -> list[str]:
    """The run ids an export takes: one run, one controller's runs, or the whole store.

    Raises
    ------
    ParameterError
        The run or controller is not in the store (the message lists what it holds), or the
        store holds no runs.
    """
    metas = store.runs()
    if run_id is not None:
        held = [m.run_id for m in metas]
        if run_id not in held:
            raise _missing(store, "run", run_id, held)
        return [run_id]
    if controller is not None:
        kept = [m.run_id for m in metas if m.controller == controller]
        if not kept:
            raise _missing(store, "controller", controller, sorted({m.controller for m in metas}))
        return kept
    if not metas:
        raise ParameterError(f"store {store.root}: holds no runs; ingest recordings first")
    return [m.run_id for m in metas]


def _missing(store: RunStore, kind: str, name: str, held: list[str]) -> ParameterError:
    shown = ", ".join(held[:20]) + (f" ... ({len(held)} in all)" if len(held) > 20 else "")
    return ParameterError(
        f"store {store.root}: no {kind} {name!r}; the store holds {kind}s: {shown or 'none'}"
    )


def export_store(
    store: RunStore,
    fmt: str,
    out_dir: str | Path,
    *,
    controller: str | None = None,
    run_ids: list[str] | None = None,
    progress: Callable[[Path], None] | None = None,
) -> list[Path]:
    """Export runs of ``store`` into the folder ``out_dir``, one file per run named from its
    run id (:func:`run_file_name`); returns the files written.

    Parameters
    ----------
    controller
        Only this controller's runs (default: every run).
    run_ids
        These runs (default: :func:`select_runs` with ``controller``).
    progress
        Called with each file once it is written.

    Raises
    ------
    ParameterError
        Unknown format, run or controller.
    ExportError
        Two run ids map to one file name.
    """
    form = _format(fmt)
    ids = run_ids if run_ids is not None else select_runs(store, controller=controller)
    out = Path(out_dir)
    names: dict[str, str] = {}
    for rid in ids:
        name = run_file_name(rid, fmt)
        if name in names:
            raise ExportError(
                f"runs {names[name]!r} and {rid!r} both map to the file name {name}; "
                "export them one by one with --run and --out"
            )
        names[name] = rid
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, rid in names.items():
        path = form.write(store.get(rid), out / name)
        written.append(path)
        if progress is not None:
            progress(path)
    return written

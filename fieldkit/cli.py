"""The ``fieldkit`` command line.

A thin layer: it parses arguments, imports the heavy modules only after parsing (so
``--help`` is instant), calls the library, and turns a :class:`~fieldkit.core.errors.FieldkitError`
into one line on stderr and a non-zero exit status, never a traceback.
"""

from __future__ import annotations

import argparse
import errno
import os
import re
import secrets
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn, TypeAlias

from fieldkit._version import __version__
from fieldkit.core.errors import FieldkitError, ParameterError
from fieldkit.core.paper import TABLE3_PASSIVE, TABLE4_PASSIVE, TABLE6_PASSIVE, body_row_text
from fieldkit.core.signals import ACTUATORS
from fieldkit.core.units import KMH

if TYPE_CHECKING:
    from fieldkit.analysis.spectra import WelchSettings
    from fieldkit.core.executor import Executor
    from fieldkit.studies.suite import StudyOutputs


Handler = Callable[[argparse.Namespace], int]


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line on stderr with exit status 2,
    as every other error of the CLI (:data:`EXIT_EPILOG`); the usage is in ``--help``."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


_Commands: TypeAlias = "argparse._SubParsersAction[_Parser]"
"""The subcommands of a parser, as each ``_add_*`` function adds its own."""


def _positive(kind: type[float] | type[int]) -> Callable[[str], float | int]:
    def parse(text: str) -> float | int:
        try:
            value = kind(text)
        except ValueError as err:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from err
        if value <= 0:
            raise argparse.ArgumentTypeError(f"{text!r} must be > 0")
        return value

    return parse


def _cmd_simulate(args: argparse.Namespace) -> int:
    from fieldkit.sim.scenario import run_simulation

    outcome = run_simulation(
        road=args.road,
        speed_mps=None if args.speed is None else args.speed * KMH,
        duration_s=args.duration,
        controller=args.controller,
        seed=args.seed,
        preset=args.preset,
        actuator=args.actuator,
        convention=args.convention,
        fs_hz=args.fs,
    )
    if args.out is not None:
        outcome.write_parquet(Path(args.out))
    print(outcome.report_text())
    return 0


def _cmd_road(args: argparse.Namespace) -> int:
    from fieldkit.sim.scenario import road_profile

    table = road_profile(
        road_class=args.road_class,
        speed_mps=args.speed * KMH,
        duration_s=args.duration,
        seed=args.seed,
        convention=args.convention,
        preset=args.preset,
        fs_hz=args.fs,
        fade_in_s=args.fade_in,
    )
    from fieldkit.sim.scenario import road_convention, write_parquet_atomic

    write_parquet_atomic(table, Path(args.out))
    conv = road_convention(args.preset, args.convention)
    print(f"wrote {len(table)} samples of 4 wheel inputs ({conv} road) to {args.out}")
    return 0


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from fieldkit.plant.params import get_preset
    from fieldkit.studies.calibrate_plant import calibrate_paper_preset

    start = get_preset(args.start) if args.start else None
    tables = ("table4",) if args.table4_only else ("table4", "table3")
    result = calibrate_paper_preset(
        n_seeds=args.seeds, duration_s=args.duration, start=start, tables=tables
    )
    print(result)
    return 0


TRAIN_METHOD, TRAIN_SEED, TRAIN_ACTUATOR = "afsa-bp", 0, "valve"
"""What ``fieldkit train`` trains without ``--method``, ``--seed``, ``--actuator``."""

_TRAIN_OPTIONS: tuple[tuple[str, str, tuple[str, ...]], ...] = (
    ("--out", "out", ("",)),
    ("--method", "method", ("",)),
    ("--seed", "seed", ("", "--build-defaults")),
    ("--max-evals", "max_evals", ("--linear",)),
)
"""Each option of ``fieldkit train`` that not every mode takes: (option, dest, the modes
that take it; ``""`` is training one model)."""


def _train_mode(args: argparse.Namespace) -> str:
    """``"--build-defaults"``, ``"--linear"`` or ``""`` (train one model), after refusing
    an option the mode does not take and a missing ``--out``."""
    mode = "--build-defaults" if args.build_defaults else "--linear" if args.linear else ""
    for option, dest, modes in _TRAIN_OPTIONS:
        if getattr(args, dest) is not None and mode not in modes:
            raise ParameterError(
                f"train{' ' + mode if mode else ''}: {option} does not apply (it is for "
                f"{' or '.join(m or 'training one model' for m in modes)}); drop it"
            )
    if not mode and args.out is None:
        raise ParameterError(
            "train: --out MODEL.json is required to train one model (or give "
            "--build-defaults or --linear to rebuild the shipped controllers)"
        )
    return mode


def _cmd_train(args: argparse.Namespace) -> int:
    mode = _train_mode(args)
    if mode == "--linear":
        from fieldkit.control.gains import gains_path
        from fieldkit.sim.tuning.linear import build_gains

        check_output(gains_path(), "file", mode)
        given: dict[str, Any] = {}  # build_gains's own defaults for the others
        if args.actuator is not None:
            given["actuators"] = (args.actuator,)
        if args.max_evals is not None:
            given["max_evals"] = args.max_evals
        build_gains(**given)
        print(f"wrote {gains_path()}")
        return 0
    seed = TRAIN_SEED if args.seed is None else args.seed
    actuator = args.actuator or TRAIN_ACTUATOR
    if mode == "--build-defaults":
        from fieldkit.core.data import data_path
        from fieldkit.sim.tuning.defaults import build_defaults

        out_dir = data_path("controllers")
        check_output(out_dir, "dir", mode)
        for name, path in build_defaults(actuator, out_dir, seed=seed).items():
            print(f"{name}: {path}")
        return 0
    from fieldkit.control import model_io
    from fieldkit.control.training.hybrid import train
    from fieldkit.control.training.target import ERROR_RATE_DEFINITION
    from fieldkit.sim.tuning.defaults import fnn_controller, provenance, tune_pipeline

    method = args.method or TRAIN_METHOD
    pipe = tune_pipeline(actuator)
    res = train(method, seed, pipe.data)
    ctrl = fnn_controller(pipe, res, f"{method}-ts")
    model_io.save(ctrl, Path(args.out), provenance(pipe, res))
    print(f"{args.out}: final_error_rate {res.final_error_rate:.2f} %")
    print(f"error rate: {ERROR_RATE_DEFINITION}")
    return 0


def _add_calibrate(sub: _Commands) -> None:
    p = sub.add_parser(
        "calibrate",
        help="refit the paper preset's unpublished parameters to Tables 4 and 3's passive rows",
        description="Fit the pitch and roll inertia and the strut orifice area to the six "
        "passive figures the paper publishes: the mean passive RMS over SEEDS class-D runs at "
        f"20 km/h (paper road convention; Table 4: {body_row_text(TABLE4_PASSIVE)}) and the "
        f"obstacle's ptp over the first 10 s (Table 3: {body_row_text(TABLE3_PASSIVE)}), by "
        "least squares on their log errors. Prints the fitted values that "
        "fieldkit/plant/params.py holds for the 'paper' preset.",
    )
    p.add_argument(
        "--table4-only", action="store_true",
        help="fit Table 4's three figures exactly instead (Table 3 is then only a check)",
    )  # fmt: skip
    p.add_argument("--seeds", type=_positive(int), default=8, help="road seeds 0..N-1")
    p.add_argument("--duration", type=_positive(float), default=50.0, help="run length [s]")
    p.add_argument("--start", default=None, help="start from this preset (default: paper)")
    p.set_defaults(handler=_cmd_calibrate)


def _add_train(sub: _Commands) -> None:
    p = sub.add_parser(
        "train",
        help="train the FNN that sets the variable universe's expansion factors",
        description="Train the fuzzy neural network of Eq. (13) with BP, PSO-BP, AFSA or "
        "AFSA-BP on the closed-loop training record and write the controller as JSON with "
        "its provenance and final_error_rate [%].",
    )
    p.add_argument(
        "--method",
        choices=("bp", "pso-bp", "afsa", "afsa-bp"),
        default=None,
        help=f"training method (default: {TRAIN_METHOD})",
    )
    p.add_argument("--seed", type=int, default=None, help=f"training seed (default: {TRAIN_SEED})")
    p.add_argument(
        "--actuator",
        choices=ACTUATORS,
        default=None,
        help=f"actuator to train for (default: {TRAIN_ACTUATOR}; with --linear: both)",
    )
    p.add_argument(
        "--out",
        default=None,
        metavar="MODEL.json",
        help="the model file to write (required to train one model; default: none with "
        "--build-defaults or --linear, which write into fieldkit/data/controllers)",
    )
    mode = p.add_mutually_exclusive_group()
    mode.add_argument(
        "--build-defaults",
        action="store_true",
        help="rebuild the shipped fuzzy controllers for --actuator with --seed (ts-fixed, "
        "vu-ts, bp-ts, afsa-bp-ts and, where the full-state structure wins, afsa-bp-ts-2in) "
        "in fieldkit/data/controllers; takes minutes",
    )
    mode.add_argument(
        "--linear",
        action="store_true",
        help="re-tune the shipped skyhook and LQR gains for --actuator "
        "(fieldkit/data/controllers/linear_gains.json); takes minutes",
    )
    p.add_argument(
        "--max-evals",
        type=_positive(int),
        default=None,
        metavar="N",
        help="with --linear: evaluations of J per controller and actuator (default: 200)",
    )
    p.set_defaults(handler=_cmd_train, outputs=(("out", "file", "--out"),))


def _require_recordings(directory: Path) -> None:
    """Refuse a folder that holds no recordings: ingesting nothing is a mistaken path."""
    from fieldkit.ingest.batch import RECORDING_SUFFIXES, find_recordings

    if not find_recordings(directory):
        kinds = ", ".join(f"*{s}" for s in RECORDING_SUFFIXES)
        raise ParameterError(
            f"{directory}: no recordings found ({kinds} or ROS 2 bag folders, hidden files "
            "skipped); give the folder the logger wrote"
        )


def _cmd_ingest(args: argparse.Namespace) -> int:
    import logging

    from fieldkit.ingest import IngestOptions
    from fieldkit.ingest.batch import ingest_on
    from fieldkit.store import RunStore

    logging.basicConfig(level=logging.INFO, format="%(message)s")
    directory = Path(args.directory)
    if not directory.is_dir():
        raise ParameterError(f"ingest: {directory} is not a directory of recordings")
    _require_recordings(directory)
    options = IngestOptions(
        force=args.force, time_base=args.time_base, max_decompressed=args.max_decompressed
    )
    with _executor(args) as ex:
        report = ingest_on(
            ex, directory, RunStore(Path(args.store)), args.channel_map, options=options
        )
    print(report)
    return EXIT_FAILED if report.n_failed else EXIT_OK


def _add_ingest(sub: _Commands) -> None:
    p = sub.add_parser(
        "ingest",
        help="ingest a directory of field recordings into a run store",
        description="Decode every recording under DIRECTORY (MCAP, ROS 1/2 bag, CSV), "
        "calibrate to SI, put every channel on one time base, resample to 200 Hz, derive the "
        "paper's signals, flag quality, and store each run (Parquet + SQLite catalog). "
        "Unchanged files are skipped; one bad recording never stops the batch: the exit "
        "status is 1 when any recording failed (each is listed), 2 when DIR holds none.",
    )
    p.add_argument("directory", metavar="DIR", help="directory of recordings")
    p.add_argument("--store", required=True, metavar="STORE", help="run store directory")
    p.add_argument(
        "--channel-map",
        default=None,
        metavar="MAP.toml",
        help="channel map for recordings of another logger (default: none, fieldkit's own "
        "topics and CSV sidecars)",
    )
    p.add_argument(
        "--time-base",
        choices=("header", "log"),
        default=None,
        help="header stamps (default) or log time",
    )
    p.add_argument("--force", action="store_true", help="re-ingest unchanged files too")
    _add_max_decompressed(p)
    _add_executor_options(p)
    p.set_defaults(handler=_cmd_ingest, outputs=(("store", "dir", "--store"),))


def _add_max_decompressed(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--max-decompressed",
        type=_positive(int),
        default=None,
        metavar="BYTES",
        help="refuse a recording whose chunks decompress to more than BYTES in all "
        "(default: 64x the file's size, at least 256 MiB; guards against decompression bombs)",
    )


def _cmd_campaign_simulate(args: argparse.Namespace) -> int:
    from fieldkit.campaign.simulate import simulate_on
    from fieldkit.campaign.synth import DEFAULT_WORKERS

    with _executor(args, DEFAULT_WORKERS) as ex:
        summary = simulate_on(
            ex, args.plan, Path(args.out), args.seed, args.runs, split_loggers=args.split_loggers
        )
    print(summary)
    return 0


def _harmonics(text: str) -> tuple[int, ...]:
    """``--harmonics``: comma-separated whole numbers >= 1."""
    try:
        out = tuple(int(v) for v in text.split(","))
    except ValueError:
        out = ()
    if not out or min(out) < 1:
        raise argparse.ArgumentTypeError(
            f"{text!r}: give whole numbers >= 1 separated by commas, e.g. 2,3"
        )
    return out


def _cmd_campaign_calibrate(args: argparse.Namespace) -> int:
    from fieldkit.campaign.plan import load_plan

    plan = load_plan(args.plan) if args.plan else None
    if args.section_only:
        from fieldkit.studies.calibrate_section import calibrate_field_section

        print(calibrate_field_section(plan, n_runs=args.runs or 8))
        return 0
    from fieldkit.studies.calibrate_vehicle import CORRUGATION_HARMONICS, calibrate_field_vehicle

    result = calibrate_field_vehicle(
        plan,
        n_runs=args.runs or 4,
        max_evaluations=args.evaluations,
        harmonics=args.harmonics or CORRUGATION_HARMONICS,
    )
    print(result)
    if result.misses:
        print(
            "fieldkit campaign calibrate: the best fit inside the physical ranges leaves "
            + ", ".join(result.misses)
            + " outside the tolerance (passive 5 %, active "
            + f"{result.tolerance_points:g} points); the field vehicle's effects cannot "
            "reach every figure of Table 6 (docs/field.md)",
            file=sys.stderr,
        )
        return 1
    return 0


def _cmd_campaign_sample(args: argparse.Namespace) -> int:
    from fieldkit.campaign.simulate import simulate_sample

    print(simulate_sample(Path(args.out)))
    return 0


def _add_campaign(sub: _Commands) -> None:
    p = sub.add_parser(
        "campaign",
        help="simulate a field campaign in the field format, or calibrate its section",
        description="The synthetic field campaign: 3 controllers x 20 runs x 50 s at 15 km/h "
        "over one section, written as MCAP recordings exactly as the sprayer's DAQ writes "
        "them, with the trial plan (campaign.toml), a manifest and the simulation truth.",
    )
    csub = p.add_subparsers(dest="campaign_command", metavar="ACTION")
    csub.required = True
    sim = csub.add_parser(
        "simulate",
        help="simulate a campaign into a directory",
        description="Simulate every run of the plan and write campaign.toml, one recording "
        "per run, manifest.json and truth/*.parquet into OUT. Same seed, same bytes.",
    )
    sim.add_argument("--out", required=True, metavar="DIR", help="campaign directory")
    sim.add_argument("--seed", type=int, default=None, help="campaign seed (default: plan's)")
    sim.add_argument(
        "--runs", type=_positive(int), default=None, help="runs per controller (default: plan's)"
    )
    sim.add_argument("--plan", default=None, metavar="campaign.toml", help="default: paper-field")
    sim.add_argument(
        "--split-loggers",
        action="store_true",
        help="write each run as a DAQ TDMS, an IMU MCAP and a CAN BLF on their own clocks, "
        "with a run manifest (true offsets and drifts in manifest.json)",
    )
    _add_executor_options(sim, "2 at most")
    sim.set_defaults(handler=_cmd_campaign_simulate, outputs=(("out", "dir", "--out"),))
    cal = csub.add_parser(
        "calibrate",
        help="fit the field section and the field vehicle to Table 6",
        description="Fit the section's roughness, wheel-track ripple and its left/right "
        "correlation (its wavelength a harmonic of the wheelbase) and the field vehicle's "
        "pump shortfall, valve latency and deadband, each "
        "inside its physical range, so the passive runs' mean RMS matches Table 6's passive "
        f"row ({body_row_text(TABLE6_PASSIVE)}) and AFSA-BP&T-S's improvement its row; prints "
        "each magnitude beside its range and the values for campaign.toml. Exit status 1 "
        "when the best fit misses a figure (passive by more than 5 %, active by more than 3 "
        "points). --section-only fits the section to the passive row alone.",
    )
    cal.add_argument("--plan", default=None, metavar="campaign.toml", help="default: paper-field")
    cal.add_argument(
        "--runs", type=_positive(int), default=None, help="runs per controller averaged "
        "(default 4; with --section-only, passive runs, default 8)",
    )  # fmt: skip
    cal.add_argument(
        "--evaluations",
        type=_positive(int),
        default=80,
        help="the solver's objective evaluations at most (Jacobians not counted)",
    )
    cal.add_argument(
        "--harmonics",
        type=_harmonics,
        default=None,
        metavar="K[,K...]",
        help="harmonics k of the corrugation's wavelength wheelbase/k to fit, one fit each, "
        "the best kept (default: fieldkit.studies.calibrate_vehicle.CORRUGATION_HARMONICS)",
    )
    cal.add_argument(
        "--section-only", action="store_true", help="fit only the section to the passive row"
    )
    cal.set_defaults(handler=_cmd_campaign_calibrate)
    smp = csub.add_parser(
        "sample",
        help="rebuild the small committed sample campaign",
        description="Rebuild the 6-run sample campaign committed under recordings/sample.",
    )
    smp.add_argument("out", metavar="DIR", help="e.g. recordings/sample")
    smp.set_defaults(handler=_cmd_campaign_sample, outputs=(("out", "dir", "DIR"),))


def _cmd_info(args: argparse.Namespace) -> int:
    from fieldkit.ingest.info import channel_map_template, inspect_file

    if args.channel_map_template and len(args.files) != 1:
        raise ParameterError(
            f"info: --channel-map-template takes one FILE, got {len(args.files)}; run it once "
            "per file"
        )
    status = EXIT_OK
    for i, name in enumerate(args.files):
        try:
            found = inspect_file(
                Path(name), args.channel_map, max_decompressed=args.max_decompressed
            )
        except FieldkitError as err:
            if len(args.files) == 1:
                raise
            print(f"fieldkit info: error: {err}", file=sys.stderr)
            status = EXIT_FAILED
            continue
        if args.channel_map_template:
            sys.stdout.write(channel_map_template(found))
        else:
            print(("\n" if i else "") + found.text())
    return status


def _add_info(sub: _Commands) -> None:
    p = sub.add_parser(
        "info",
        help="what a recording holds: streams, channels, units, rates, gaps, clocks, metadata",
        description="Describe each FILE (MCAP, ROS 1/2 bag, CSV and every other format "
        "`fieldkit ingest` reads): streams and channels with types, units, sample counts, "
        "rates and durations; gaps (count, longest, total); log time minus header stamp "
        "(median, spread) per stream; the file's metadata. --channel-map-template prints a "
        "starter channel map (TOML) for a foreign file instead. An unreadable file is one "
        "line on stderr and exit status 1.",
    )
    p.add_argument("files", nargs="+", metavar="FILE", help="recordings to describe")
    p.add_argument(
        "--channel-map-template",
        action="store_true",
        help="print a channel map TOML to complete for FILE (one file) instead",
    )
    p.add_argument(
        "--channel-map",
        default=None,
        metavar="MAP.toml",
        help="describe the file as ingest sees it through this channel map (default: none)",
    )
    _add_max_decompressed(p)
    p.set_defaults(handler=_cmd_info)


def _cmd_export(args: argparse.Namespace) -> int:
    from fieldkit.export import export_run, export_store, run_file_name, select_runs
    from fieldkit.store import RunStore

    root = Path(args.store)
    if not (root / "catalog.sqlite").is_file():
        raise ParameterError(f"export: {root} is not a run store (no catalog.sqlite)")
    store = RunStore(root)
    out = Path(args.out)
    if args.run is not None:
        select_runs(store, run_id=args.run)
        check_output(out, "file", "--out")
        path = export_run(store.get(args.run), args.format, out)
        print(f"wrote {path}")
        return EXIT_OK
    ids = select_runs(store, controller=args.controller)
    check_output(out, "dir", "--out")
    written = export_store(store, args.format, out, run_ids=ids)
    first = run_file_name(ids[0], args.format)
    print(f"wrote {len(written)} {args.format} files to {out} ({first} ...)")
    return EXIT_OK


EXPORT_FORMATS = ("csv", "parquet", "mf4", "tdms", "mcap")
"""The ``--format`` choices of ``fieldkit export`` (the keys of
:data:`fieldkit.export.FORMATS`, listed here so ``--help`` imports nothing heavy)."""


def _add_export(sub: _Commands) -> None:
    p = sub.add_parser(
        "export",
        help="export a run, a controller's runs or a whole store to CSV, Parquet, MDF4, "
        "TDMS or an SI MCAP",
        description="Write stored runs in SI units for other tools: csv (Excel; headers "
        "'name [unit]', time from the run start [s]), parquet (units in the schema), mf4 "
        "(MDF4 for asammdf's GUI, units per channel), tdms (NI, unit_string properties), "
        "mcap (one topic per channel for PlotJuggler and Foxglove; layouts in "
        "recordings/layouts). --run RUN_ID writes one file at --out; --controller NAME "
        "writes that controller's runs, and neither the whole store, into the folder --out, "
        "one file per run named from its run id. An unknown run or controller is exit "
        "status 2 (the message lists what the store holds), a write error 1.",
    )
    p.add_argument("store", metavar="STORE", help="run store directory")
    which = p.add_mutually_exclusive_group()
    which.add_argument(
        "--run",
        default=None,
        metavar="RUN_ID",
        help="export this run only, to the file --out (default: every run, or --controller's)",
    )
    which.add_argument(
        "--controller",
        default=None,
        metavar="NAME",
        help="export this controller's runs into the folder --out (default: every run)",
    )
    p.add_argument("--format", required=True, choices=EXPORT_FORMATS, help="file format")
    p.add_argument(
        "--out",
        required=True,
        metavar="PATH",
        help="the file to write (with --run) or the folder to write into",
    )
    p.set_defaults(handler=_cmd_export)


def _cmd_demo(args: argparse.Namespace) -> int:
    from fieldkit.demo import run_demo

    with _executor(args) as ex:
        run_demo(Path(args.root), runs=args.runs, n_seeds=args.seeds, fig8=args.fig8, executor=ex)
    return 0


def _add_demo(sub: _Commands) -> None:
    p = sub.add_parser(
        "demo",
        help="the main job on the embedded default: campaign, ingest, analysis, report",
        description="Build the demo field campaign if absent (recordings/demo), ingest it "
        "(recordings/demo-store), run the paper's simulation studies, select the best-matched "
        "runs and write reports/demo/report.html, report.pdf and tables/*.csv.",
    )
    p.add_argument("--root", default=".", help="directory holding recordings/ and reports/")
    p.add_argument(
        "--runs", type=_positive(int), default=None, help="runs per controller (default: 20)"
    )
    _add_study_inputs(p)
    _add_executor_options(p, dask=False)
    p.set_defaults(handler=_cmd_demo, outputs=(("root", "dir", "--root"),))


def _add_study_inputs(p: argparse.ArgumentParser) -> None:
    """The inputs of the paper's simulation studies a report embeds: ``--seeds``, ``--fig8``."""
    p.add_argument("--seeds", type=_positive(int), default=8, help="Table 4 road seeds")
    p.add_argument(
        "--fig8",
        default=None,
        metavar="FIG8.json",
        help="Fig. 8 curves from `fieldkit study fig8 --out FILE` (default: the committed "
        "fieldkit/data/studies/fig8.json)",
    )


def _welch_settings(segment_s: float | None) -> WelchSettings | None:
    """The PSD settings ``--psd-segment`` asks for: that segment, not adapted; None: the
    default settings, which adapt to short runs."""
    if segment_s is None:
        return None
    from fieldkit.analysis.spectra import WelchSettings

    return WelchSettings(segment_s=segment_s, adapt=False)


def _cmd_report(args: argparse.Namespace) -> int:
    from fieldkit.report.build import report_from_runs
    from fieldkit.store import RunStore

    source = Path(args.source)
    is_store = (source / "catalog.sqlite").exists()
    if not (is_store or source.is_dir()):
        raise ParameterError(
            f"report: {source} is neither a run store (no catalog.sqlite) nor a campaign "
            "directory of recordings"
        )
    if not is_store:
        _require_recordings(source)
    store = RunStore(source if is_store else Path(args.out) / "store")
    files: list[Path] = []
    n_failed = 0
    with _executor(args) as ex:
        if not is_store:
            from fieldkit.ingest.batch import ingest_on

            batch = ingest_on(ex, source, store)
            print(batch)
            n_failed = batch.n_failed
            files = sorted(p for p in source.rglob("*") if p.is_file() and p.suffix != ".parquet")
        studies = _studies(args, ex)
        paths = report_from_runs(
            store,
            Path(args.out),
            campaign=args.campaign,
            simulation_tables=studies.tables,
            simulation_figures=studies.figures,
            files=files,
            command=sys.argv,
            campaign_dir=source if (source / "manifest.json").exists() else None,
            executor=ex,
            welch=_welch_settings(args.psd_segment),
            working_day_h=args.working_day,
        )
    print(f"wrote {paths.html}, {paths.pdf} ({paths.pdf_engine}) and {len(paths.tables)} tables")
    return EXIT_FAILED if n_failed else EXIT_OK  # the batch line above lists the failures


def _studies(args: argparse.Namespace, executor: Executor) -> StudyOutputs:
    """The paper's simulation studies ``--with-studies`` asks for (none without it)."""
    from fieldkit.studies.suite import StudyOutputs, read_fig8, run_studies

    if not args.with_studies:
        return StudyOutputs()
    return run_studies(n_seeds=args.seeds, fig8=read_fig8(args.fig8)[1], executor=executor)


def _add_report(sub: _Commands) -> None:
    p = sub.add_parser(
        "report",
        help="write the HTML/PDF test report of a run store or campaign directory",
        description="Select the best-matched run per controller, compute Table 6 with the "
        "all-runs statistics, ISO 2631-1 comfort and data quality, and write OUT/report.html "
        "(self-contained), OUT/report.pdf and OUT/tables/*.csv. A campaign directory is "
        "ingested into OUT/store first.",
    )
    p.add_argument("source", metavar="STORE_OR_CAMPAIGN")
    p.add_argument("--out", required=True, metavar="OUT", help="output directory")
    p.add_argument(
        "--campaign", default=None, help="only this campaign of the store (default: all)"
    )
    p.add_argument("--with-studies", action="store_true", help="add the paper's simulation studies")
    _add_study_inputs(p)
    p.add_argument(
        "--psd-segment",
        type=_positive(float),
        default=None,
        metavar="S",
        help="Welch segment of the PSDs [s], used as given (resolution 1/S Hz; every run "
        "must be at least S long); default: 10 s, or for a run shorter than that the "
        "largest power-of-two segment that averages 4 segments, stated on the plot",
    )
    p.add_argument(
        "--working-day",
        type=_positive(float),
        default=8.0,
        metavar="HOURS",
        help="hours of driving per day behind the operator's daily exposure A(8) [h]",
    )
    _add_executor_options(p)
    p.set_defaults(handler=_cmd_report, outputs=(("out", "dir", "--out"),))


def _cmd_plan(args: argparse.Namespace) -> int:
    from fieldkit.analysis.field import AXIS_NAMES, CONTROLLER_LABELS
    from fieldkit.analysis.planning import PlanSettings, format_plan, plan_campaign
    from fieldkit.analysis.selection import select_best_runs
    from fieldkit.store import RunStore
    from fieldkit.store.runstore import runs_from_store

    root = Path(args.store)
    if not (root / "catalog.sqlite").is_file():
        raise ParameterError(f"plan: {root} is not a run store (no catalog.sqlite)")
    settings = PlanSettings(
        half_width_pct=args.half_width,
        difference_pct=args.difference,
        power=args.power,
        alpha=args.alpha,
    )
    store = RunStore(root)
    runs = runs_from_store(store, args.campaign)
    if not runs:
        known = sorted({m.campaign for m in store.runs()})
        if args.campaign is not None:
            raise ParameterError(
                f"plan: store {root} holds no campaign {args.campaign!r}; campaigns: {known}"
            )
        raise ParameterError(f"plan: store {root} holds no runs; ingest a campaign first")
    selection = select_best_runs(runs)
    plan = plan_campaign(runs, selection, settings=settings)
    print(format_plan(plan, labels=CONTROLLER_LABELS, metric_labels=AXIS_NAMES))
    return EXIT_OK


def _cmd_gap(args: argparse.Namespace) -> int:
    from fieldkit.checks.gap import GapSettings, field_gap
    from fieldkit.core.atomic import atomic_path, atomic_write_bytes
    from fieldkit.plant.params import get_preset
    from fieldkit.store import RunStore

    root = Path(args.store)
    if not (root / "catalog.sqlite").is_file():
        raise ParameterError(f"gap: {root} is not a run store (no catalog.sqlite)")
    store = RunStore(root)
    metas = store.runs(campaign=args.campaign)
    if not metas:
        where = f" of campaign {args.campaign!r}" if args.campaign else ""
        raise ParameterError(f"gap: store {root} holds no runs{where}; ingest a campaign first")
    preset = args.preset
    if preset is None:
        presets = sorted({str(m.extra.get("sprayer", "paper")) for m in metas})
        if len(presets) > 1:
            raise ParameterError(
                f"gap: the runs of {root} name several sprayers {presets}; choose the design "
                "model with --preset"
            )
        preset = presets[0]
    settings = GapSettings(runs_per_controller=args.runs_per_controller)
    with _executor(args) as ex:
        gap = field_gap(
            store, get_preset(preset), executor=ex, settings=settings, campaign=args.campaign
        )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(out / "effects.csv", gap.effects.to_csv(index=False).encode())
    atomic_write_bytes(out / "waterfall.csv", gap.waterfall.to_csv(index=False).encode())
    fig = gap.plot()
    with atomic_path(out / "waterfall.png") as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    print(gap)
    print(f"wrote {out / 'effects.csv'}, {out / 'waterfall.csv'} and {out / 'waterfall.png'}")
    return EXIT_OK


def _add_gap(sub: _Commands) -> None:
    p = sub.add_parser(
        "gap",
        help="the gap between simulation and field: a waterfall from the design model's "
        "promise through each identified field effect to the measured improvement",
        description="Reconstruct the road under every usable run, replay each run's "
        "controller over it with the design model (step 'model'), identify the field "
        "effects from the recordings (valve commands, strut pressures, accelerations) and "
        "replay again with them added one after the other (cumulative), beside the measured "
        "all-runs improvement of Table 6 (step 'measured'). Prints the waterfall and the "
        "identified effects; writes OUT/effects.csv (effect,value,unit,uncertainty,...), "
        "OUT/waterfall.csv (controller,axis,step,improvement_pct) and OUT/waterfall.png. "
        "Effects the recordings cannot identify are named with the reason and left out. "
        "Method: docs/field.md.",
    )
    p.add_argument("store", metavar="STORE", help="run store (a folder with catalog.sqlite)")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for the CSV files")
    p.add_argument(
        "--campaign", default=None, help="only this campaign of the store (default: all)"
    )
    p.add_argument(
        "--preset",
        default=None,
        help="plant preset of the design model (default: the runs' sprayer metadata)",
    )
    p.add_argument(
        "--runs-per-controller",
        type=_positive(int),
        default=None,
        metavar="N",
        help="replay a seeded subset of N usable runs per controller (default: every usable "
        "run; the measured step always takes every usable run)",
    )
    _add_executor_options(p)
    p.set_defaults(handler=_cmd_gap, outputs=(("out", "dir", "--out"),))


def _probability(text: str) -> float:
    try:
        value = float(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from err
    if not 0.0 < value < 1.0:
        raise argparse.ArgumentTypeError(f"{text!r} must be between 0 and 1")
    return value


def _add_plan(sub: _Commands) -> None:
    p = sub.add_parser(
        "plan",
        help="runs per controller the next trial needs, from a store's observed spread",
        description="From the RMS spread of each controller's valid runs (the selection's "
        "candidates), print per controller and axis the runs per controller needed for a 95 % "
        "CI of the improvement rate of +-HALF_WIDTH points (delta method, t quantile) and "
        "for POWER to detect a difference of DIFFERENCE points of improvement (two-sided "
        "two-sample t-test at ALPHA). Formulas: docs/analysis.md.",
    )
    p.add_argument("store", metavar="STORE", help="run store (a folder with catalog.sqlite)")
    p.add_argument(
        "--campaign", default=None, help="only this campaign of the store (default: all)"
    )
    p.add_argument(
        "--half-width",
        type=_positive(float),
        default=2.0,
        metavar="POINTS",
        help="target half-width of the improvement rate's 95 %% CI [points of %%]",
    )
    p.add_argument(
        "--difference",
        type=_positive(float),
        default=5.0,
        metavar="POINTS",
        help="difference of improvement rate to detect [points of %%]",
    )
    p.add_argument("--power", type=_probability, default=0.8, help="power of the test [-]")
    p.add_argument(
        "--alpha", type=_probability, default=0.05, help="significance level of the test [-]"
    )
    p.set_defaults(handler=_cmd_plan)


def _cmd_study(args: argparse.Namespace) -> int:
    from fieldkit.studies import suite as ps

    if args.study_command == "fig8":
        curves = ps.compute_fig8(tuple(range(args.seeds)), actuator=args.actuator)
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        from fieldkit.core.atomic import atomic_write_bytes

        atomic_write_bytes(out, curves.to_json().encode())
        print(f"Fig. 8, median final error rate over seeds {list(curves.seeds)} [%]:")
        for method, value in curves.final().items():
            print(f"  {method:<8} {value:6.2f}")
        print(f"error rate: {curves.definition}")
        print(f"wrote {out}")
        return 0
    if args.study_command == "limits":
        from fieldkit.studies.limits import limits_report

        print(limits_report(args.actuator))
        return 0
    if args.study_command == "fig5":
        from fieldkit.studies.fig5 import fig5_lines, fig5_table

        compare = "linear" if args.observer == "nonlinear" else "nonlinear"
        f5 = fig5_table(args.seeds, observer=args.observer, compare=compare)
        print("\n".join(fig5_lines(f5)))
        return 0
    from fieldkit.studies.tables import comparison_study

    controllers = None if args.controllers is None else args.controllers.split(",")
    study = comparison_study(
        controllers, table=args.study_command, actuator=args.actuator, n_seeds=args.seeds
    )
    name = args.study_command if args.actuator == "valve" else f"{args.study_command}-ideal"
    table = study.to_report_table(name)
    cost = study.cost_table(f"{name}-cost")
    print(table.to_text())
    print()
    print(cost.to_text())
    if args.out:
        out = Path(args.out)
        table.to_csv(out)
        cost_out = cost.to_csv(out.with_name(f"{out.stem}-cost{out.suffix}"))
        print(f"wrote {out} and {cost_out}")
    return 0


def _add_study(sub: _Commands) -> None:
    p = sub.add_parser(
        "study",
        help="run a simulation study: Tables 3, 4, Figs. 5, 8, or the controller's limits",
        description="Run one simulation study and print it beside the paper's numbers.",
    )
    ssub = p.add_subparsers(dest="study_command", metavar="STUDY")
    ssub.required = True
    for name, text in (
        ("table3", "obstacle, ptp of the first 10 s (Table 3)"),
        ("table4", "class D road at 20 km/h, RMS over 50 s (Table 4)"),
    ):
        t = ssub.add_parser(
            name,
            help=text,
            description=f"{text}, for passive, BP&T-S, AFSA-BP&T-S, skyhook and LQR under "
            "one actuator model.",
        )
        t.add_argument("--actuator", choices=ACTUATORS, default="valve", help="actuator model")
        t.add_argument("--seeds", type=_positive(int), default=8, help="road seeds 0..N-1")
        t.add_argument(
            "--controllers",
            default=None,
            metavar="NAMES",
            help="comma-separated controller names or MODEL.json paths, passive added "
            "(default: the table's rows)",
        )
        t.add_argument(
            "--out", default=None, metavar="FILE.csv", help="write the table (default: print only)"
        )
        t.set_defaults(handler=_cmd_study, outputs=(("out", "file", "--out"),))
    f5 = ssub.add_parser(
        "fig5",
        help="observer tracking index Er (Fig. 5), nonlinear and linear observers",
        description="Er of Eq. (9) per estimated quantity on the class D road at 20 km/h, "
        "passive and under the valve with AFSA-BP&T-S, beside the paper's.",
    )
    f5.add_argument("--seeds", type=_positive(int), default=1, help="road seeds 0..N-1")
    f5.add_argument(
        "--observer",
        choices=("nonlinear", "linear"),
        default="nonlinear",
        help="observer whose Er leads each line (the other is printed beside it)",
    )
    f5.set_defaults(handler=_cmd_study)
    f8 = ssub.add_parser(
        "fig8",
        help="FNN training error rate of AFSA, BP, PSO-BP, AFSA-BP (Fig. 8)",
        description="Train every method with seeds 0..N-1 and write the curves as JSON (the "
        "committed fieldkit/data/studies/fig8.json is this command's output with 5 seeds).",
    )
    f8.add_argument("--seeds", type=_positive(int), default=5, help="training seeds 0..N-1")
    f8.add_argument("--actuator", choices=ACTUATORS, default="ideal", help="actuator model")
    f8.add_argument("--out", required=True, metavar="FIG8.json")
    f8.set_defaults(handler=_cmd_study, outputs=(("out", "file", "--out"),))
    lim = ssub.add_parser(
        "limits",
        help="what bounds the controllers: sampled inertial loop, universe, valve limits",
        description="The stability bound of the sampled inertial term (closed form, linearised "
        "plant, nonlinear plant), a roll-channel gain scan, the spread of J over the "
        "fixed, classic and FNN universes and, with --actuator valve, the shipped gains on a "
        "valve with more flow or less lag; training roads only (fieldkit.studies.limits).",
    )
    lim.add_argument("--actuator", choices=ACTUATORS, default="ideal", help="actuator model")
    lim.set_defaults(handler=_cmd_study)


def _executor_value(parser: str, option: str) -> Callable[[str], str]:
    """An argparse type that checks ``option``'s value with ``fieldkit.core.executor``'s
    ``parser`` (imported on use: ``--help`` stays instant)."""

    def check(text: str) -> str:
        import importlib

        try:
            getattr(importlib.import_module("fieldkit.core.executor"), parser)(text)
        except ParameterError as err:
            raise argparse.ArgumentTypeError(str(err).removeprefix(f"{option} ")) from err
        return text

    return check


def _add_executor_options(
    p: argparse.ArgumentParser, workers_default: str = "one per CPU core", *, dask: bool = True
) -> None:
    """Where the command's per-run tasks run: ``--workers`` and, with ``dask``, one of
    ``--scheduler`` and ``--cluster`` (:func:`_executor` builds the executor from them)."""
    p.add_argument(
        "--workers",
        type=_positive(int),
        default=None,
        metavar="N",
        help=f"worker processes of the per-run tasks (default: {workers_default}; 1: all in "
        "this process)",
    )
    if not dask:
        return
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--scheduler",
        type=_executor_value("parse_scheduler", "--scheduler"),
        default=None,
        metavar="tcp://HOST:PORT",
        help="run the per-run tasks on this Dask distributed cluster (default: local "
        "processes, no server)",
    )
    g.add_argument(
        "--cluster",
        type=_executor_value("parse_cluster", "--cluster"),
        default=None,
        metavar="local:N",
        help="start a local Dask cluster of N worker processes for the per-run tasks "
        "(default: none)",
    )


def _executor(args: argparse.Namespace, default_workers: int | None = None) -> Executor:
    """The command's one executor, from ``--workers``, ``--cluster`` or ``--scheduler``
    (:func:`fieldkit.core.executor.executor_from_options`; ``default_workers`` without
    them, None: every core); every stage of the command runs on it. Close it (``with``)."""
    from fieldkit.core.executor import executor_from_options

    return executor_from_options(
        getattr(args, "scheduler", None),
        getattr(args, "cluster", None),
        args.workers,
        default_workers=default_workers,
    )


def _add_simulate(sub: _Commands) -> None:
    p = sub.add_parser(
        "simulate",
        help="simulate the sprayer over a road with a controller",
        description="Simulate the 7-DOF sprayer with nonlinear HPS struts over a road, print "
        "RMS and peak-to-peak of body, pitch and roll acceleration, optionally write the "
        "time histories to Parquet.",
    )
    p.add_argument(
        "--road",
        default="class-d",
        help="class-a .. class-h (ISO 8608), obstacle (paper-equivalent, one-sided) or "
        "obstacle-literal (the paper's text); default class-d",
    )
    p.add_argument(
        "--speed",
        type=_positive(float),
        default=None,
        help="speed [km/h]; default: the paper's study (20 km/h on class roads, the "
        "obstacle reading's nominal speed: 36 km/h for obstacle, 3.6 for obstacle-literal)",
    )
    p.add_argument(
        "--duration",
        type=_positive(float),
        default=None,
        help="duration [s]; default 50 on class roads, 20 on obstacles",
    )
    p.add_argument(
        "--controller",
        default="passive",
        help="passive, skyhook, lqr, ts-fixed, vu-ts, bp-ts, afsa-bp-ts, afsa-bp-ts-2in, "
        "or a MODEL.json",
    )
    p.add_argument("--seed", type=int, default=0, help="road seed")
    p.add_argument("--preset", default="paper", help="plant preset (paper, ordinary)")
    p.add_argument(
        "--actuator",
        choices=ACTUATORS,
        default="valve",
        help="valve: proportional-valve cylinder with Table 5's limits (default); "
        "ideal: force actuator without limits",
    )
    p.add_argument(
        "--convention",
        choices=("iso", "paper"),
        default=None,
        help="road PSD convention: iso (correct ISO 8608 PSD) or paper (the doubled PSD the "
        "paper's numbers need); default: the preset's (paper for --preset paper)",
    )
    p.add_argument("--fs", type=_positive(float), default=1000.0, help="step rate [Hz]")
    p.add_argument(
        "--out", metavar="FILE.parquet", help="write time histories here (default: print only)"
    )
    p.set_defaults(handler=_cmd_simulate, outputs=(("out", "stream", "--out"),))


def _add_road(sub: _Commands) -> None:
    p = sub.add_parser(
        "road",
        help="generate the four wheel input profiles of an ISO 8608 road",
        description="Generate ISO 8608 wheel inputs (t, q_fl, q_fr, q_rl, q_rr in m) with "
        "the filtered-white-noise generator of Eq. (8) and write them to Parquet.",
    )
    p.add_argument("--class", dest="road_class", default="D", help="ISO 8608 class A..H")
    p.add_argument("--speed", type=_positive(float), default=20.0, help="speed [km/h]")
    p.add_argument("--duration", type=_positive(float), default=50.0, help="duration [s]")
    p.add_argument("--seed", type=int, default=0, help="seed")
    p.add_argument(
        "--convention",
        choices=("iso", "paper"),
        default=None,
        help="road PSD convention: iso (correct ISO 8608 PSD) or paper (the doubled PSD the "
        "paper's numbers need); default: the preset's, as in `fieldkit simulate` (paper for "
        "--preset paper, iso otherwise)",
    )
    p.add_argument(
        "--preset", default="paper", help="plant preset: wheelbase, track, road convention"
    )
    p.add_argument("--fs", type=_positive(float), default=1000.0, help="sample rate [Hz]")
    p.add_argument(
        "--fade-in", type=float, default=None, metavar="S",
        help="fade-in of the roughness [s of travel] (default 2, as in every simulation; "
        "0: the stationary road from the first sample)",
    )  # fmt: skip
    p.add_argument("--out", required=True, metavar="FILE.parquet")
    p.set_defaults(handler=_cmd_road, outputs=(("out", "stream", "--out"),))


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``fieldkit`` command."""
    parser = _Parser(
        prog="fieldkit",
        description="Field-data pipeline and test analysis for active hydro-pneumatic "
        "suspension trials of large high-clearance sprayers.",
    )
    parser.add_argument("--version", action="version", version=f"fieldkit {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for add in _ADDERS:
        add(sub)
    for p in _all_parsers(parser):
        p.formatter_class = _Formatter
        p.epilog = f"{p.epilog} {EXIT_EPILOG}" if p.epilog else EXIT_EPILOG
    return parser


_ADDERS: list[Callable[[_Commands], None]] = [
    _add_simulate,
    _add_road,
    _add_calibrate,
    _add_train,
    _add_ingest,
    _add_campaign,
    _add_report,
    _add_demo,
    _add_study,
    _add_info,
    _add_export,
    _add_plan,
    _add_gap,
]


def _command_name(args: argparse.Namespace) -> str:
    action = getattr(args, "campaign_command", None) or getattr(args, "study_command", None)
    return f"{args.command} {action}" if action else str(args.command)


EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
"""Exit statuses of every command (documented in each ``--help`` by :data:`EXIT_EPILOG`)."""

EXIT_EPILOG = (
    "exit status: 0 everything done; 1 a run-time error (an unwritable or missing output "
    "folder, a read-only target, a full disk, a failed step) or some recordings failed to "
    "ingest; 2 a usage error (a bad option, name or input path, a folder without "
    "recordings); 130 interrupted. Errors are one line on stderr."
)


class OutputError(FieldkitError):
    """An output path cannot be written: the message names the path, the cause and what
    to do instead."""


class _Formatter(argparse.HelpFormatter):
    """Help that states every default: ``(default: X)`` is appended to an option's help
    unless the text already names its default (options whose default is None say in words
    what they fall back to); switches and required options have none to state."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if (
            "default" in text
            or not action.option_strings
            or action.required
            or action.default is None
            or action.default is False
            or action.default is argparse.SUPPRESS
            or isinstance(action, argparse._HelpAction | argparse._VersionAction)
        ):
            return text
        return f"{text} (default: %(default)s)" if text else "default: %(default)s"


def _all_parsers(parser: argparse.ArgumentParser) -> Iterator[argparse.ArgumentParser]:
    """``parser`` and every subcommand parser below it."""
    yield parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in dict.fromkeys(action.choices.values()):
                yield from _all_parsers(sub)


_WHY: dict[int, tuple[str, str]] = {
    errno.ENOSPC: ("no space left on the device", "free space or write elsewhere"),
    errno.EDQUOT: ("the disk quota is exhausted", "free space or write elsewhere"),
    errno.EROFS: ("the file system is read-only", "write to a writable location"),
    errno.EACCES: ("permission denied", "choose a location you can write to"),
    errno.EPERM: ("operation not permitted", "choose a location you can write to"),
    errno.ENOENT: ("no such file or folder", "check the path or create the folder first"),
    errno.ENOTDIR: ("a part of the path is a file, not a folder", "check the path"),
    errno.EISDIR: ("it is a folder", "give a file name"),
    errno.EEXIST: ("it exists and cannot be replaced", "remove it or choose another path"),
}  # fmt: skip


def _os_error_text(err: OSError, fallback: Path | None) -> str:
    """One line for an ``OSError``: the path, what is wrong and what to do."""
    code = err.errno
    if code is None:  # pyarrow's I/O errors carry the errno in the message only
        found = re.search(r"\[errno (\d+)\]", str(err), re.IGNORECASE)
        code = int(found.group(1)) if found else None
    name = err.filename if err.filename is not None else fallback
    why, todo = _WHY.get(code or -1, (err.strerror or str(err), "check the path"))
    where = f"{name}: " if name is not None else ""
    return f"{where}{why}; {todo}"


def _probe_writable(folder: Path) -> None:
    """Create and remove a hidden file in ``folder``: the one test of writability that
    also holds for root and for read-only mounts."""
    probe = folder / f".fieldkit-probe-{os.getpid()}-{secrets.token_hex(4)}"
    os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
    probe.unlink()


def check_output(path: Path, kind: str, option: str) -> None:
    """Refuse an output the command could not write, before any work is done.

    Parameters
    ----------
    path
        The output path given with ``option``.
    kind
        ``"dir"`` (a folder, created if missing), ``"file"`` (a regular file, replaced
        atomically) or ``"stream"`` (a file, or an existing device or FIFO written in
        place, such as ``/dev/null``).
    option
        The option that named it, for the message.

    Raises
    ------
    OutputError
        Naming the path, what is wrong and what to do.
    """
    what = f"{option} {path}"
    if path.exists():
        if kind == "dir" and not path.is_dir():
            raise OutputError(f"{what}: exists and is not a folder; give a folder path")
        if kind != "dir" and path.is_dir():
            raise OutputError(f"{what}: is a folder; give a file name")
        if kind == "file" and not path.is_file():
            raise OutputError(f"{what}: is not a regular file; give a file path")
        if not os.access(path, os.W_OK):
            raise OutputError(f"{what}: is read-only; make it writable or choose another path")
        if kind == "stream" and not path.is_file():
            return
        folder = path if kind == "dir" else path.parent
    else:
        folder = path.parent if kind != "dir" else path
        while not folder.exists() and folder != folder.parent:
            folder = folder.parent
        if not folder.is_dir():
            raise OutputError(
                f"{what}: {folder} is a file, so no folder can be created under it; "
                "choose another path"
            )
    try:
        _probe_writable(folder)
    except OSError as err:
        why, todo = _WHY.get(err.errno or -1, (err.strerror or str(err), "choose another path"))
        raise OutputError(f"{what}: cannot create files in {folder}: {why}; {todo}") from err


def _outputs(args: argparse.Namespace) -> list[tuple[Path, str, str]]:
    """The command's output paths: (path, kind, option) from its ``outputs`` default."""
    found = []
    for dest, kind, option in getattr(args, "outputs", ()):
        value = getattr(args, dest, None)
        if value is not None:
            found.append((Path(value), kind, option))
    return found


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (:data:`EXIT_EPILOG`)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    handler: Handler = args.handler
    outputs = _outputs(args)
    try:
        for path, kind, option in outputs:
            check_output(path, kind, option)
        return handler(args)
    except FieldkitError as err:
        print(f"fieldkit {_command_name(args)}: error: {err}", file=sys.stderr)
        return EXIT_USAGE if isinstance(err, ParameterError) else EXIT_FAILED
    except OSError as err:
        text = _os_error_text(err, outputs[0][0] if outputs else None)
        print(f"fieldkit {_command_name(args)}: error: {text}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print(f"fieldkit {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED

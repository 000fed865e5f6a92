"""Command-line interface. It parses arguments and calls the library; nothing more."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from . import __version__
from .errors import BlfControlError

BUNDLED = ("paper",)


def _load(name: str):  # noqa: ANN202 - returns a Scenario
    from .scenarios import paper_scenario

    if name == "paper":
        return paper_scenario()
    raise click.UsageError(
        f"unknown scenario {name!r}: the bundled scenarios are {', '.join(BUNDLED)}"
    )


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="blfcontrol")
@click.option("--debug", is_flag=True, help="Show the full traceback on errors.")
@click.pass_context
def cli(ctx: click.Context, debug: bool) -> None:
    """Joint-position-constrained adaptive output-feedback control of robot manipulators."""
    ctx.obj = {"debug": debug}


@cli.command()
@click.argument("scenario", metavar="SCENARIO")
@click.option(
    "--out", "out", type=click.Path(file_okay=False, path_type=Path), required=True,
    help="Folder for figure.png, summary.json and result.npz (created if missing).",
)
@click.option("--duration", type=float, default=None, help="Override the simulated time [s].")
@click.option("--quiet", is_flag=True, help="No progress bar and no table.")
def run(scenario: str, out: Path, duration: float | None, quiet: bool) -> None:
    """Simulate SCENARIO (bundled: 'paper') and write its figure, summary and result into --out."""
    from .report import format_summary, write_report
    from .simulate import simulate

    sc = _load(scenario)
    if duration is not None:
        sc = sc.replace(duration=duration)
    if quiet:
        result = simulate(sc)
    else:
        with click.progressbar(length=1000, label=f"simulating {sc.name} ({sc.duration:g} s)",
                               file=sys.stderr) as bar:
            done = [0]

            def progress(frac: float) -> None:
                k = int(frac * 1000)
                bar.update(k - done[0])
                done[0] = k

            result = simulate(sc, progress=progress)
    is_paper = scenario == "paper"
    summary = write_report(
        result, out, late_after=30.0, late_band_deg=0.05 if is_paper else None, claims=is_paper
    )
    if not quiet:
        click.echo(format_summary(summary, late_after=30.0))
        click.echo(f"wrote {out / 'figure.png'}, {out / 'summary.json'}, {out / 'result.npz'}")
    if not summary["constraint_held"]:
        sys.exit(3)


def main() -> None:
    """Entry point: one readable line on error (exit 2), a traceback only with --debug."""
    debug = "--debug" in sys.argv[1:]
    try:
        cli.main(standalone_mode=False)
    except click.exceptions.Abort:
        click.echo("aborted", err=True)
        sys.exit(130)
    except click.ClickException as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except BlfControlError as exc:
        if debug:
            raise
        click.echo(f"error: {exc}", err=True)
        sys.exit(2)
    except OSError as exc:
        if debug:
            raise
        click.echo(f"error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), err=True)
        sys.exit(2)


if __name__ == "__main__":  # pragma: no cover
    main()

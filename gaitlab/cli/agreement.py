"""``gaitlab agreement``: gaitlab against a clinic's reference system, one pair or a study."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from gaitlab.cli._app import app, language_option


@app.command()
def agreement(
    source: Annotated[
        Path,
        typer.Argument(
            metavar="SESSION|PAIRS.csv",
            help="A gaitlab output folder (analyze or metrics) with --reference, or a study's "
            "pairs file (CSV: session, reference[, offset_s][, name][, walkway_columns]; paths "
            "relative to the file).",
        ),
    ],
    out: Annotated[Path, typer.Option("--out", help="Output folder (written whole).")],
    reference: Annotated[
        Path | None,
        typer.Option(
            "--reference",
            help="The reference: a C3D / TRC / BVH file, a walkway's per-footfall CSV, a Smart "
            "Walker Database trial folder, a simulator truth folder or another gaitlab output "
            "folder.",
        ),
    ] = None,
    offset: Annotated[
        float | None,
        typer.Option("--offset", metavar="SECONDS",
                     help="Reference time = session time + SECONDS (default: found).")
    ] = None,
    walkway_columns: Annotated[
        Path | None,
        typer.Option("--walkway-columns", metavar="FILE",
                     help="Column mapping (TOML or JSON) of a walkway export in another layout."),
    ] = None,
    no_pdf: Annotated[bool, typer.Option("--no-pdf", help="Write the HTML report only.")] = False,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="Replace an agreement folder gaitlab wrote.")
    ] = False,
    language: Annotated[str | None, language_option("the report")] = None,
) -> None:
    """Agreement of gaitlab with a reference system: bias, limits of agreement, ICC, curves."""
    from gaitlab.agreement.output import check_study_output, write_study
    from gaitlab.agreement.study import PairSpec, read_pairs, run_study
    from gaitlab.errors import InputError
    from gaitlab.report.i18n import resolve_language

    resolve_language(language)  # an unknown language is refused before any work
    if source.is_file() and source.suffix.lower() == ".csv" and reference is None:
        if offset is not None or walkway_columns is not None:
            raise InputError("--offset and --walkway-columns apply to one pair; a pairs file "
                             "gives them per row (offset_s, walkway_columns)")
        specs = read_pairs(source)
    elif reference is None:
        raise InputError(f"{source}: give --reference REF (or a pairs file, CSV, for a study)")
    else:
        specs = [PairSpec(source.name or str(source), source, reference, offset,
                          walkway_columns)]
    inputs = [p for s in specs for p in (s.session, s.reference, s.walkway_columns) if p]
    check_study_output(out, inputs, overwrite=overwrite)
    study = run_study(specs)
    write_study(study, out, overwrite=overwrite, language=language, pdf=not no_pdf)
    for pair in study.pairs:
        off = pair.offset
        typer.echo(
            f"{pair.spec.name}: offset {off.offset_s:+.3f} s ({off.method}), "
            f"{len(pair.matched)} matched cycles"
        )
        for line in pair.warnings:
            typer.echo(f"  warning: {line}", err=True)
    for spec, why in study.failed:
        typer.echo(f"{spec.name}: not compared: {why}", err=True)
    typer.echo(f"{len(study.pairs)} pair(s) → {out}")

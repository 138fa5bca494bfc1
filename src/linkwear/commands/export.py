"""``linkwear export``: a design's (or a whole walker's) parts for the laser cutter: DXF, SVG and a parts list."""

from __future__ import annotations

from ..errors import InvalidInputError
from ..mechanism import load_mechanism
from ..units import m_to_mm
from ..walker import load_walker, with_overrides
from .common import COMMAND_FLAGS, add_design_options, check_output_dir, design_lengths, names_walker, parse_set

COMMAND_FLAGS["export"] = {
    "bar_width_mm": "--bar-width",
    "thickness_mm": "--thickness",
    "hole_mm": "--hole",
    "material": "--material",
    "formats": "--format",
    "sheet_width_mm": "--sheet-width",
    "gap_mm": "--gap",
}


def register(subparsers):
    """Add the ``export`` subcommand."""
    p = subparsers.add_parser(
        "export",
        help="write a design's or walker's parts for fabrication (DXF, SVG, parts list CSV)",
        description="MECHANISM is a built-in mechanism or description file (with the design options of "
        "evaluate), or a built-in walker or walker file (every leg's parts, with the machine's counts).",
    )
    add_design_options(p)
    p.add_argument("--out", required=True, metavar="DIR", help="folder to write NAME-parts.{svg,dxf,csv} into")
    p.add_argument("--format", default="svg,dxf", metavar="LIST", help="drawings: svg, dxf or svg,dxf (default)")
    p.add_argument("--bar-width", type=float, default=12.0, metavar="MM", help="width of a bar (default 12)")
    p.add_argument("--thickness", type=float, default=6.0, metavar="MM", help="sheet thickness (default 6)")
    p.add_argument("--hole", type=float, default=4.0, metavar="MM", help="hole diameter (default 4)")
    p.add_argument("--material", default="plywood 6 mm", help="material named in the parts list")
    p.add_argument("--sheet-width", type=float, default=600.0, metavar="MM", help="sheet width (default 600)")
    p.add_argument("--gap", type=float, default=4.0, metavar="MM", help="space between parts (default 4)")
    p.add_argument("--no-frame", action="store_true", help="leave out the frame part (the ground pins)")
    p.add_argument("--one-each", action="store_true", help="lay out one of each part, not every copy")
    p.add_argument(
        "--walker", action="store_true", help="export NAME as a walker (a built-in walker named like a mechanism)"
    )
    p.set_defaults(func=cmd_export)


def _design(args):
    """``(design, lengths, assembly)``: a mechanism with the design options, or a walker with --set on every leg."""
    if names_walker(args.mechanism, args.walker):
        for flag, given in (("--assembly", args.assembly), ("--design", args.design)):
            if given:
                raise InvalidInputError(
                    f"The '{flag}' option of export applies to a mechanism; {args.mechanism!r} is a walker (each "
                    "leg has its own mode and lengths; use --set NAME=MM to change every leg's lengths)."
                )
        return with_overrides(load_walker(args.mechanism), lengths_mm=parse_set(args.set)), None, None
    mech = load_mechanism(args.mechanism)
    return mech, design_lengths(mech, args), mech.assembly(args.assembly).name


def cmd_export(args) -> int:
    """Check every option, make every file in memory, then write them; exit 1 if the design does not assemble."""
    from ..report.parts_files import check_formats, export_sheet, sheet_files, write_files

    out = check_output_dir(args.out, "--out")
    formats = check_formats([f.strip() for f in args.format.split(",")])
    design, lengths, assembly = _design(args)
    options = dict(
        bar_width_mm=args.bar_width,
        thickness_mm=args.thickness,
        hole_mm=args.hole,
        material=args.material,
        sheet_width_mm=args.sheet_width,
        gap_mm=args.gap,
        frame=not args.no_frame,
        all_copies=not args.one_each,
    )
    sheet = export_sheet(design, lengths, assembly, **options)
    paths = write_files(sheet_files(sheet, formats), out)
    pieces = len(sheet.placements)
    size = f"{m_to_mm(sheet.width):.0f} x {m_to_mm(sheet.height):.0f} mm"
    print(f"{design.name}: {len(sheet.parts)} parts, {pieces} pieces on a sheet of {size}")
    for path in paths:
        print(f"wrote {path}")
    return 0

"""``ndi-studio sample``: a synthetic part with a known true surface and its simulated scan.

Writes the scan as a binary PLY point cloud (mm, IRB-120 base frame) and, with
``--truth``, the true surface as a binary PLY triangle mesh; both atomically.

``NAME`` ``random`` draws a part (outline, surface, placement) and its scan settings from
``--seed`` (:mod:`ndi_studio.samples.random_parts`); ``--spacing``, ``--noise``,
``--outliers`` and ``--table``/``--no-table`` override the drawn settings only when given.
``--spec`` writes what was drawn (or, for a named sample, the scan settings) as JSON.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from ..atomic import native_stderr_silenced, write_text, write_with
from ..errors import NdiError
from ..samples import PART_NAMES
from ..samples.scan_params import LABEL_FIXTURE, LABEL_PART, LABEL_TABLE, ScanParams
from .numbers import number

NAME = "sample"
HELP = "make a sample part with a known true surface and a simulated scan of it"
EXAMPLE = "ndi-studio sample airfoil --out scan.ply --truth truth.ply --spacing 0.5 --noise 0.05 --seed 0 --table"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("name", metavar="NAME",
                        help=f"sample part: {', '.join(PART_NAMES)}, or random (a part drawn from --seed)")
    parser.add_argument("--out", required=True, metavar="SCAN.ply", help="scan point cloud to write (binary PLY)")
    parser.add_argument("--truth", metavar="TRUTH.ply", help="also write the true surface mesh (binary PLY)")
    parser.add_argument("--spec", metavar="SPEC.json", help="also write what was drawn / the scan settings (JSON)")
    parser.add_argument("--spacing", type=number(0, 20), default=None,
                        help=f"scanner ray spacing at the part's mid height, mm (default {ScanParams.spacing}; "
                             "random: drawn)")
    parser.add_argument("--noise", type=number(0, 5, True), default=None,
                        help=f"Gaussian noise sigma per axis, mm (default {ScanParams.noise}; random: drawn)")
    parser.add_argument("--outliers", type=number(0, 0.5, True, unit=""), default=None,
                        help=f"fraction of points with a wrong depth, 4-40 mm off (default "
                             f"{ScanParams.outlier_fraction}; random: drawn)")
    parser.add_argument("--seed", type=int, default=None,
                        help=f"random seed (default {ScanParams.seed}); with random it also chooses the part")
    parser.add_argument("--table", action=argparse.BooleanOptionalAction, default=None,
                        help="also scan a table plane and the fixture under the part (default off; random: drawn)")


def _check_suffix(path: str, allowed: tuple[str, ...], what: str) -> Path:
    p = Path(path)
    if p.suffix.lower() not in allowed:
        raise NdiError(f"{path}: the {what} must be a {' or '.join(allowed)} file", f"name it like {p.stem}{allowed[0]}")
    return p


def _overrides(args: argparse.Namespace) -> dict:
    given = {"spacing": args.spacing, "noise": args.noise, "outlier_fraction": args.outliers, "table": args.table}
    return {k: v for k, v in given.items() if v is not None}


def run(args: argparse.Namespace) -> int:
    import open3d as o3d  # the part makers and the ray caster load only when the command runs

    from ..meshio import write_triangle_mesh
    from ..samples.parts import make_part
    from ..samples.random_parts import random_part
    from ..samples.scanner import simulate_scan

    out = _check_suffix(args.out, (".ply",), "scan")
    truth = _check_suffix(args.truth, (".ply",), "true mesh") if args.truth else None
    spec_path = _check_suffix(args.spec, (".json",), "spec") if args.spec else None
    seed = ScanParams.seed if args.seed is None else args.seed
    if args.name == "random":
        sample = random_part(seed)
        over = _overrides(args)
        params = dataclasses.replace(sample.scan, **over)
        part = sample.part
        spec = dict(sample.spec)
        if over:
            spec["scan"] = {**spec["scan"], **over, "overridden": sorted(over)}
    else:
        params = ScanParams(**{"seed": seed, **_overrides(args)})
        part = make_part(args.name)
        spec = {"name": part.name, "description": part.description, "area_mm2": part.area,
                "scan": {"spacing": params.spacing, "noise": params.noise,
                         "outlier_fraction": params.outlier_fraction, "seed": params.seed, "table": params.table}}
    scan = simulate_scan(part, params)
    pcd = scan.to_point_cloud()
    def check(tmp):
        from ..scan.importer import ply_header

        try:
            n = ply_header(tmp).get("vertex")
        except NdiError as e:
            return e.message
        return None if n == len(pcd.points) else f"it holds {n} of {len(pcd.points)} points"

    def write(tmp):
        with native_stderr_silenced():
            return o3d.io.write_point_cloud(str(tmp), pcd, write_ascii=False)

    write_with(out, write, check if out.suffix.lower() == ".ply" else None)
    if truth is not None:
        write_triangle_mesh(part.mesh, truth)
    lo, hi = part.bounds()
    n_part = int((scan.labels == LABEL_PART).sum())
    n_fix = int((scan.labels == LABEL_FIXTURE).sum())
    n_tab = int((scan.labels == LABEL_TABLE).sum())
    print(f"part       {part.name}: {part.description}")
    print(f"true area  {part.area:.1f} mm²; mesh {len(part.vertices)} vertices, {len(part.triangles)} triangles; "
          f"box [{lo[0]:.1f} {lo[1]:.1f} {lo[2]:.1f}] .. [{hi[0]:.1f} {hi[1]:.1f} {hi[2]:.1f}] mm")
    extra = f", fixture {n_fix}, table {n_tab}" if params.table else ""
    print(f"points     {len(scan.points)} written (part {n_part}{extra}; outliers {int(scan.outlier.sum())}); "
          f"spacing {params.spacing:g} mm, noise {params.noise:g} mm, seed {params.seed}")
    if args.name == "random":
        for key, label in (("outline", "outline"), ("surface", "surface"), ("placement", "placement"),
                           ("scan", "scanner")):
            print(f"{label:<10} {json.dumps(spec[key], separators=(', ', ': '))}")
        if spec.get("rejected"):
            print(f"redrawn    {'; '.join(spec['rejected'])}")
    print(f"scan       {out}")
    if truth is not None:
        print(f"truth      {truth}")
    if spec_path is not None:
        write_text(spec_path, json.dumps(spec, indent=2) + "\n")
        print(f"spec       {spec_path}")
    return 0

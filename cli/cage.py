"""``suture cage``: *Cages rigs (thesis chapter 4): bind, deform, influence."""

from __future__ import annotations

from pathlib import Path

import click
from suture.cli.app import (
    common,
    emit_json,
    force_option,
    json_option,
    progress_for,
    read_options,
    say,
    warn,
)
from suture.pipeline.cages.stage import (
    BindOptions,
    DeformOptions,
    InfluenceOptions,
    bind_asset,
    deform_asset,
    influence_asset,
)
from suture.pipeline.core.read_options import ReadOptions


@click.group(
    "cage",
    epilog="Example: suture cage bind build/model --cages rig.usda && suture cage deform build/model --pose posed.usda",
)
def cage_group() -> None:
    """Multi-cage rigs: bind a mesh to closed cages, deform it by posed cages, show the blend regions."""


@cage_group.command(
    "bind",
    epilog="Example: suture cage bind build/model --cages rig.usda --coords mvc --per-cage cages.json",
)
@click.argument("asset", type=click.Path(path_type=Path))
@click.option(
    "--cages", "cages_file", required=True, type=click.Path(dir_okay=False, path_type=Path),
    help="USD/OBJ/glTF file of closed cage meshes (mesh names are cage names).",
)  # fmt: skip
@click.option(
    "--coords", type=click.Choice(["mvc", "gc", "hc"]), default="mvc", show_default=True,
    help="Coordinates of cages (and join cages) without their own setting.",
)  # fmt: skip
@click.option(
    "--per-cage", "per_cage", type=click.Path(dir_okay=False, path_type=Path),
    help='JSON: {"cages": {"name": {"coords": "gc", "h": 0.4, "parent": "P", "borders": {"other": 0.3}}}}.',
)  # fmt: skip
@click.option(
    "--h", "h", default=0.6, show_default=True, type=click.FloatRange(0, 1, min_open=True),
    help="Boundary weight parameter of Eq. 20.",
)  # fmt: skip
@click.option(
    "--distance", type=click.Choice(["auto", "mvc", "hc"]), default="auto", show_default=True,
    help="Coordinates for Omega's distances (Eq. 16): auto = MVC in convex join cages, HC otherwise.",
)  # fmt: skip
@read_options
@force_option
@json_option
@common
def bind_cmd(asset: Path, cages_file: Path, coords: str, per_cage: Path | None, h: float, distance: str,
             read: ReadOptions, force: bool, as_json: bool) -> None:  # fmt: skip
    """Bind every mesh of ASSET to the cages; writes cage.usdc (cage prims and sparse bindings)."""
    with progress_for("cage bind") as progress:
        r = bind_asset(
            asset, cages_file, BindOptions(coords, per_cage, h, distance, force, read), progress
        )
    if as_json:
        emit_json(r.report())
        return
    for c in r.cages:
        say(
            f"cage {c.name}: {c.coords}, h {c.h}, {c.vertices} vertices, neighbours {', '.join(c.neighbours) or '-'}"
        )
    for m in r.meshes:
        say(f"{m.mesh}: {m.points} points, {m.weights} stored weights")
    say(f"wrote {r.layer}")


@cage_group.command("deform", epilog="Example: suture cage deform build/model --pose posed.usda")
@click.argument("asset", type=click.Path(path_type=Path))
@click.option(
    "--pose", "pose", required=True, type=click.Path(dir_okay=False, path_type=Path),
    help="USD file with the cage meshes (matched by name), moved, optionally time-sampled.",
)  # fmt: skip
@click.option(
    "-o",
    "--output",
    "layer",
    default="deform.usdc",
    show_default=True,
    help="Layer file name in the asset folder.",
)
@read_options
@force_option
@json_option
@common
def deform_cmd(
    asset: Path, pose: Path, layer: str, read: ReadOptions, force: bool, as_json: bool
) -> None:
    """Write the meshes' deformed points (time samples for animated poses) into deform.usdc."""
    r = deform_asset(asset, pose, DeformOptions(layer, force, read))
    if r.ignored:
        warn(f"{pose}: meshes that name no cage, ignored: {', '.join(r.ignored)}")
    if r.unposed:
        warn(f"{pose}: no mesh for cages {', '.join(r.unposed)}; they keep their rest shape")
    if as_json:
        emit_json(r.report())
        return
    say(f"posed cages: {', '.join(r.cages_posed)}; {len(r.time_samples) or 'no'} time samples")
    say(f"wrote {r.layer}")


@cage_group.command("influence", epilog="Example: suture cage influence build/model")
@click.argument("asset", type=click.Path(path_type=Path))
@read_options
@force_option
@json_option
@common
def influence_cmd(asset: Path, read: ReadOptions, force: bool, as_json: bool) -> None:
    """Paint the boundary weight b (Fig. 50) as a blue-red displayColor in influence.usda."""
    r = influence_asset(asset, InfluenceOptions(force, read))
    if as_json:
        emit_json(r.report())
        return
    say(f"wrote {r.layer}")

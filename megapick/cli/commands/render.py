"""``megapick render SCENARIO.yaml --out F.png``: what the camera sees, and an overview of the cell.

Writes ``F.png`` (the camera's RGB, depth colour-mapped and segmentation side by side) and
``F_overview.png`` (a wide view of the robot, the table and the blocks) next to it.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

HELP = "render a scenario: camera RGB | depth | segmentation (F.png) and an overview (F_overview.png)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", type=Path, help="scenario YAML file")
    parser.add_argument("--out", type=Path, required=True, metavar="F.png", help="output PNG")
    parser.add_argument("--seed", type=int, default=None, help="layout and noise seed (default: the scenario's)")
    parser.add_argument(
        "--width", type=int, default=None, help="sensor width (px); the height follows 16:9 unless given"
    )
    parser.add_argument("--height", type=int, default=None, help="sensor height (px)")
    parser.add_argument(
        "--region",
        default=None,
        help="'table' (the crop that shows the table), 'full', or u0,v0,u1,v1 (pixels of the sensor image)",
    )
    parser.add_argument(
        "--renderer", choices=("auto", "egl", "tiny"), default=None, help="renderer (default: scenario's)"
    )
    parser.add_argument("--no-noise", action="store_true", help="render the depth without the sensor noise model")
    parser.add_argument(
        "--repeat", type=int, default=1, metavar="N", help="time N frames and print median / p95 / max render times"
    )


def _parse_region(text: str | None) -> str | tuple[int, int, int, int] | None:
    from megapick.errors import MegapickError

    if text is None or text in ("table", "full"):
        return text
    try:
        vals = tuple(int(v) for v in text.split(","))
    except ValueError:
        vals = ()
    if len(vals) != 4:
        raise MegapickError(f"--region must be 'table', 'full' or u0,v0,u1,v1 pixels, got {text!r}")
    return vals  # type: ignore[return-value]


def camera_spec(base, width: int | None, height: int | None, region: str | None, renderer: str | None):
    """The scenario's camera spec with the command-line overrides applied."""
    from megapick.errors import MegapickError
    from megapick.sim.camera import resolve_region, sensor_model

    kw = {}
    if width is not None or height is not None:
        w = width if width is not None else round(base.width * height / base.height)
        h = height if height is not None else round(w * base.height / base.width)
        if w < 16 or h < 16 or w > 8192 or h > 8192:
            raise MegapickError(f"sensor size must be 16..8192 px, got {w}x{h}")
        kw.update(width=int(w), height=int(h))
        if region is None:
            region = "table"  # the scenario's region is in pixels of its own resolution
    if renderer is not None:
        kw["renderer"] = renderer
    spec = dataclasses.replace(base, **kw)
    reg = _parse_region(region)
    if reg is not None:
        spec = dataclasses.replace(spec, region=reg)
        spec = dataclasses.replace(spec, region=resolve_region(spec, sensor_model(spec)))
    return spec


def _label(img, text: str):
    import cv2

    cv2.putText(img, text, (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(img, text, (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 1, cv2.LINE_AA)
    return img


def segmentation_colors(seg, highlight=None):
    """(H, W, 3) uint8: a colour per body id, black background.

    Bodies in ``highlight`` (the blocks) get distinct saturated hues (golden-ratio steps), the
    others (table, walls, robot) shades of grey, so blocks stand out.
    """
    import colorsys

    import numpy as np

    out = np.zeros((*seg.shape, 3), dtype=np.uint8)
    marked = sorted(highlight or ())
    for body in np.unique(seg):
        if body < 0:
            continue
        if body in marked:
            r, g, b = colorsys.hsv_to_rgb((marked.index(body) * 0.618034) % 1.0, 0.8, 0.95)
        else:
            r = g = b = 0.25 + 0.5 * ((body * 0.381966) % 1.0)
        out[seg == body] = (int(r * 255), int(g * 255), int(b * 255))
    return out


def depth_colors(depth):
    """(H, W, 3) uint8: depth through the turbo colour map (near red .. far blue), NaN black; and the range (m)."""
    import numpy as np
    from matplotlib import colormaps

    valid = np.isfinite(depth)
    if not valid.any():
        return np.zeros((*depth.shape, 3), dtype=np.uint8), (0.0, 0.0)
    lo, hi = np.percentile(depth[valid], [1, 99])
    t = np.clip((np.where(valid, depth, hi) - lo) / max(hi - lo, 1e-6), 0, 1)
    rgb = (colormaps["turbo"](1.0 - t)[..., :3] * 255).astype(np.uint8)
    rgb[~valid] = 0
    return rgb, (float(lo), float(hi))


def composite(frame, labels: dict[int, str] | None = None):
    """RGB | depth | segmentation side by side (H, 3W, 3) uint8, with captions."""
    import numpy as np

    rgb = _label(frame.rgb.copy(), "RGB")
    d, (lo, hi) = depth_colors(frame.depth)
    _label(d, f"depth {lo:.2f}-{hi:.2f} m (NaN black)")
    s = _label(segmentation_colors(frame.segmentation, set(labels or ())), "segmentation (blocks in colour)")
    return np.concatenate([rgb, d, s], axis=1)


def run(args: argparse.Namespace) -> int:
    import time

    import imageio.v2 as imageio

    from megapick.console import console, print_table
    from megapick.errors import MegapickError
    from megapick.model.scenario import load_scenario
    from megapick.sim.cell import Cell

    out: Path = args.out
    if out.suffix.lower() != ".png":
        raise MegapickError(f"--out must name a .png file, got {str(out)!r}")
    scenario = load_scenario(args.scenario)
    spec = camera_spec(scenario.camera, args.width, args.height, args.region, args.renderer)
    t0 = time.perf_counter()
    cell = Cell.from_scenario(scenario, seed=args.seed, camera=spec)
    try:
        setup_s = time.perf_counter() - t0
        if args.repeat < 1:
            raise MegapickError(f"--repeat must be at least 1, got {args.repeat}")
        cell.capture(noise=False)  # the first frame of a renderer carries its start-up cost
        times, cpu = [], []
        for _ in range(args.repeat):
            c0 = time.process_time()
            frame = cell.capture(noise=not args.no_noise)
            cpu.append(time.process_time() - c0)
            times.append(frame.render_s)
        overview = cell.overview_camera().capture(noise=False)
        labels = {b.body: f"{bid} {b.cls}" for bid, b in cell.blocks.items()}
        rows = []
        for bid, blk in cell.blocks.items():
            mask = frame.segmentation == blk.body
            if mask.any():
                vs, us = mask.nonzero()
                rows.append((bid, blk.cls, int(mask.sum()), f"{us.max() - us.min() + 1} x {vs.max() - vs.min() + 1}"))
            else:
                rows.append((bid, blk.cls, 0, "not visible"))
        image = composite(frame, labels)
    finally:
        cell.close()
    out.parent.mkdir(parents=True, exist_ok=True)
    overview_path = out.with_name(out.stem + "_overview.png")
    imageio.imwrite(out, image)
    imageio.imwrite(overview_path, overview.rgb)
    u0, v0, u1, v1 = frame.region
    console.print(
        f"camera: {frame.camera.width}x{frame.camera.height} px, region ({u0}, {v0}, {u1}, {v1}) of the "
        f"{spec.width}x{spec.height} sensor, renderer {frame.renderer}, render {frame.render_s * 1000:.0f} ms "
        f"(overview {overview.render_s * 1000:.0f} ms; cell set-up {setup_s:.2f} s)"
    )
    if args.repeat > 1:
        import numpy as np

        t = np.asarray(times) * 1000
        console.print(
            f"render time over {len(t)} frames ({'with' if not args.no_noise else 'without'} noise): "
            f"median {np.median(t):.0f} ms, p95 {np.percentile(t, 95):.0f} ms, max {t.max():.0f} ms; "
            f"CPU time (all threads) median {np.median(cpu) * 1000:.0f} ms"
        )
    print_table(
        f"Blocks seen ({scenario.name}, seed {scenario.seed if args.seed is None else args.seed})",
        ("block", "class", "pixels", "box w x h (px)"),
        rows,
    )
    console.print(f"wrote {out} ({image.shape[1]}x{image.shape[0]}: RGB | depth | segmentation)")
    console.print(f"wrote {overview_path} ({overview.rgb.shape[1]}x{overview.rgb.shape[0]})")
    return 0

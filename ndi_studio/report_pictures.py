"""The inspection report's pictures of the part: its segments, and the passes in the
order the robot runs them.

Both are drawn by the scan map's offscreen renderer (:mod:`.scanmap_render`: Open3D in
a child process, matplotlib's projection where it is unavailable), from the same view
as the scan map, so the three pictures line up. ``segments.png``: each segment's
triangles in its colour (:data:`.palette.SEGMENT_COLORS`; a segment that failed the
preconditions grey), labelled with its id at its centre. ``passes.png``: the part
grey, each pass a line from light to dark in run order (planned passes blue,
supplementary ones orange), numbered at its start, transits dashed grey. Units mm, robot base frame.
"""

from __future__ import annotations

import os
from typing import Sequence

import numpy as np

from .atomic import atomic_path
from .errors import NdiError
from .palette import FAILED_COLOR, GREEN, MESH_COLOR, RED, SEGMENT_COLORS, TRANSIT_LINE
from .scanmap_render import Picture, Scene, View, choose_view, draw_surface
from .surface.topology import union_arrays
from .types import Plan

#: pass lines run from this colour (first pass) to the next (last), RGB 0–1
FIRST_PASS, LAST_PASS = np.array([0.55, 0.78, 1.0]), np.array([0.0, 0.12, 0.45])
#: supplementary passes (:attr:`~ndi_studio.types.Pass.kind`) run from this to the next
FIRST_FILL, LAST_FILL = np.array([1.0, 0.78, 0.4]), np.array([0.72, 0.28, 0.0])


def segment_picture(meshes: Sequence, ids: Sequence[int], ok: Sequence[bool], plan: Plan, surface,
                    path: str | os.PathLike, *, width_px: int = 1280, title: str = "") -> Picture:
    """The segments (``meshes``, their ``ids`` and whether each met the preconditions)
    seen as the scan map sees ``surface``; written to ``path``."""
    v, t, owner = union_arrays(list(meshes))
    view = choose_view(surface, plan)
    px_w, px_h = _size(view, width_px)
    palette = np.asarray(SEGMENT_COLORS, dtype=float)
    seg_rgb = np.array([palette[k % len(palette)] if good else FAILED_COLOR for k, good in enumerate(ok)]).reshape(-1, 3)
    colors = seg_rgb[owner] if len(owner) else np.zeros((0, 3))
    labels = []
    for k, sid in enumerate(ids):
        tri = t[owner == k]
        if len(tri):
            labels.append((v[tri].reshape(-1, 3).mean(axis=0), f"S{sid}"))
    scene = Scene(v, t, colors, np.zeros((0, 2, 3)), np.zeros((0, 3)), np.zeros((0, 3)), view, px_w, px_h)
    legend = [(tuple(seg_rgb[k]), f"segment {sid}" + ("" if ok[k] else " (not planned alone)"))
              for k, sid in enumerate(ids)][:12]
    return Picture(scene, lambda image: _compose(path, scene, image, labels, legend, title))


def reachability_picture(surface, ok, plan: Plan, path: str | os.PathLike, *, width_px: int = 1280,
                         title: str = "") -> Picture:
    """The part's surface (a SurfaceModel) with the triangles the robot can inspect where
    the part lies (``ok`` (T,) bool) green and the others red; written to ``path``."""
    view = choose_view(surface, plan)
    px_w, px_h = _size(view, width_px)
    colors = np.where(np.asarray(ok, dtype=bool)[:, None], np.asarray(GREEN), np.asarray(RED))
    scene = Scene(surface.vertices, surface.triangles, colors, np.zeros((0, 2, 3)), np.zeros((0, 3)),
                  np.zeros((0, 3)), view, px_w, px_h)
    legend = [(tuple(GREEN), "reachable where it lies"), (tuple(RED), "no inspection pose the robot reaches")]
    return Picture(scene, lambda image: _compose(path, scene, image, [], legend, title))


def given_up_picture(surface, kind: np.ndarray, plan: Plan, path: str | os.PathLike, *, width_px: int = 1280,
                     title: str = "") -> Picture:
    """The area the program leaves out because of the robot or the cell: per triangle
    ``kind`` (T,) int, 0 in the program's reach, 1 blocked by an obstacle (orange), 2
    unreachable where the part lies (red); written to ``path``."""
    view = choose_view(surface, plan)
    px_w, px_h = _size(view, width_px)
    palette = np.array([GREEN, (0.95, 0.55, 0.1), RED])
    colors = palette[np.clip(np.asarray(kind, dtype=int), 0, 2)]
    scene = Scene(surface.vertices, surface.triangles, colors, np.zeros((0, 2, 3)), np.zeros((0, 3)),
                  np.zeros((0, 3)), view, px_w, px_h)
    legend = [(tuple(GREEN), "in the program's reach"), ((0.95, 0.55, 0.1), "blocked by a fixture, the table or "
              "the part"), (tuple(RED), "unreachable where the part lies")]
    return Picture(scene, lambda image: _compose(path, scene, image, [], legend, title))


def pass_order_picture(plan: Plan, surface, path: str | os.PathLike, *, width_px: int = 1280,
                       title: str = "") -> Picture:
    """The plan's passes in run order over ``surface`` (grey), numbered, planned
    passes in blues and supplementary ones in oranges (light first, dark last), the
    transits between them; written to ``path``."""
    view = choose_view(surface, plan)
    px_w, px_h = _size(view, width_px)
    lift = 0.004 * max(view.half_w, view.half_h)
    passes = [p for p in plan.passes() if len(p)]
    segs, cols, labels, prev = [], [], [], None
    for k, p in enumerate(passes):
        pts = p.points + lift * p.rotations()[:, :, 2]
        f = k / max(len(passes) - 1, 1)
        if prev is not None:
            segs.append(np.stack([prev, pts[0]])[None])
            cols.append(np.asarray(TRANSIT_LINE)[None])
        if len(p) > 1:
            segs.append(np.stack([pts[:-1], pts[1:]], axis=1))
            lo, hi = (FIRST_FILL, LAST_FILL) if p.kind == "supplementary" else (FIRST_PASS, LAST_PASS)
            cols.append(np.repeat(((1 - f) * lo + f * hi)[None], len(p) - 1, axis=0))
        labels.append((pts[0], str(k + 1)))
        prev = pts[-1]
    S = np.concatenate(segs) if segs else np.zeros((0, 2, 3))
    C = np.concatenate(cols) if cols else np.zeros((0, 3))
    sm_v, sm_t = surface.vertices, surface.triangles
    colors = np.tile(np.asarray(MESH_COLOR, dtype=float), (len(sm_t), 1))
    scene = Scene(sm_v, sm_t, colors, S, C, np.zeros((0, 3)), view, px_w, px_h)
    legend = [(tuple(FIRST_PASS), "first pass"), (tuple(LAST_PASS), "last pass"),
              (tuple(TRANSIT_LINE), "transit between passes")]
    if any(p.kind == "supplementary" for p in passes):
        legend[2:2] = [(tuple(FIRST_FILL), "first supplementary pass"), (tuple(LAST_FILL), "last supplementary pass")]
    return Picture(scene, lambda image: _compose(path, scene, image, labels, legend, title, numbered=True))


def _size(view: View, width_px: int) -> tuple[int, int]:
    return int(width_px), int(round(int(width_px) * view.half_h / view.half_w))


def _compose(path, scene: Scene, image, labels, legend, title: str, numbered: bool = False) -> None:
    """The PNG: the offscreen image (or the triangles projected by matplotlib), labels
    at their 3-D places, a legend and the title."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    view, px_w, px_h = scene.view, scene.px_w, scene.px_h
    dpi = 100
    fig = Figure(figsize=(px_w / dpi, px_h / dpi + 1.0), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_axes([0.07, 0.8 / (px_h / dpi + 1.0), 0.9, (px_h / dpi) / (px_h / dpi + 1.0) * 0.92])
    ext = [-view.half_w, view.half_w, -view.half_h, view.half_h]
    draw_surface(ax, view, scene.vertices, scene.triangles, scene.colors, image)
    if image is None:
        if len(scene.segs):
            s2 = view.project(scene.segs.reshape(-1, 3))[:, :2].reshape(-1, 2, 2)
            ax.add_collection(LineCollection(s2, colors=scene.seg_colors, linewidths=1.4))
    for p, text in labels:
        u, v, _ = view.project(np.asarray(p, dtype=float)[None])[0]
        ax.annotate(text, (u, v), fontsize=8 if numbered else 11, ha="center", va="center", weight="bold",
                    bbox={"boxstyle": "circle" if numbered else "round", "fc": "white", "ec": "black", "lw": 0.6})
    ax.set_xlim(ext[0], ext[1])
    ax.set_ylim(ext[2], ext[3])
    ax.set_aspect("equal")
    ax.set_xlabel("u (mm, view plane)" if not view.is_top else f"x − {view.center[0]:.1f} (mm, base frame)")
    ax.set_ylabel("v (mm, view plane)" if not view.is_top else f"y − {view.center[1]:.1f} (mm)")
    ax.set_title(title, fontsize=10)
    fig.legend(handles=[Patch(color=c, label=lab) for c, lab in legend], loc="lower center",
               ncol=min(len(legend), 6), fontsize=8, frameon=False)
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=dpi, metadata={"Software": None})
    except OSError as e:
        raise NdiError(f"cannot write the picture {path}: {e.strerror or e}", "check that the folder is writable") from None

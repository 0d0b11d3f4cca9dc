"""The scan-map picture: which parts of the surface a plan inspects.

Per triangle: green = inspected by exactly one pass, blue = by more than one, red =
never (from :class:`ndi_studio.coverage.CoverageResult.tri_pass_count`). Pass
polylines are drawn on top (dark: inspecting moves, grey: skip-ahead and moves
between passes) with orange markers at skip-ahead points (``scan`` false).

The view is orthographic, looking at the part against its area-weighted mean normal
(turned to the side the probes are on), so a flat part is seen from straight above;
axes are in mm in the view plane (base-frame x and y for a part seen from +z).

Two renderers, both ending in a PNG composed by matplotlib (legend, figures) and
written atomically:

- ``open3d``: Filament's ``OffscreenRenderer`` (Open3D 0.19, Filament's OpenGL
  backend) on an EGL surfaceless context, here Mesa's llvmpipe (Debian packages
  libegl1, libegl-mesa0, libgl1-mesa-dri): no display needed. Orthographic, unlit,
  post-processing off, so the palette's colours come out exact. It runs in a child
  process, so that a missing driver (which can abort the process) or the library's
  prints to stdout never reach the caller, under a watchdog with one retry
  (:mod:`.render_child`).
- ``matplotlib``: Agg, painter's algorithm on the projected triangles; always works.

``renderer="auto"`` tries Open3D and falls back to matplotlib with a logged warning;
the one used is logged and returned.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from .atomic import atomic_path
from .coverage import CoverageResult, SurfaceModel, as_surface
from .errors import NdiError
from .palette import BLUE, GREEN, ORANGE, RED, SCAN_LINE, TRANSIT_LINE, triangle_colors  # noqa: F401
from .render_child import RenderChild, render_open3d
from .types import Plan

log = logging.getLogger(__name__)

RENDERERS = ("auto", "open3d", "matplotlib")


@dataclass(frozen=True)
class View:
    """Orthographic view: centre (3,), right/up/toward (3,) orthonormal (toward points
    at the viewer), half_w/half_h: half extents of the picture in the view plane, mm."""

    center: np.ndarray
    right: np.ndarray
    up: np.ndarray
    toward: np.ndarray
    half_w: float
    half_h: float

    @property
    def is_top(self) -> bool:
        return bool(self.toward[2] > 1 - 1e-9)

    def project(self, pts: np.ndarray) -> np.ndarray:
        """(N, 3) → (N, 3): view-plane u, v and depth (larger = nearer the viewer)."""
        d = np.asarray(pts, dtype=float) - self.center
        return np.stack([d @ self.right, d @ self.up, d @ self.toward], axis=1)


def choose_view(surface: SurfaceModel, plan: Plan, aspect_limits=(0.5, 2.0)) -> View:
    """Look against the area-weighted mean normal, flipped towards the mean probe axis."""
    n = (surface.normals * surface.areas[:, None]).sum(axis=0)
    passes = [p for p in plan.passes() if len(p)]
    if passes:
        axis = np.concatenate([p.rotations()[:, :, 2] for p in passes]).sum(axis=0)
    else:
        axis = np.array([0.0, 0.0, 1.0])
    if np.linalg.norm(n) < 1e-6 * surface.total_area:
        n = axis if np.linalg.norm(axis) > 1e-9 else np.array([0.0, 0.0, 1.0])
    n = n / np.linalg.norm(n)
    if np.dot(n, axis) < 0 or (np.linalg.norm(axis) < 1e-9 and n[2] < 0):
        n = -n
    if n[2] > 0.999:  # flat part seen from above: keep base-frame x, y
        n = np.array([0.0, 0.0, 1.0])
        right, up = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    else:
        ref = np.array([0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
        right = np.cross(ref, n)
        right /= np.linalg.norm(right)
        up = np.cross(n, right)
    lo, hi = surface.vertices.min(axis=0), surface.vertices.max(axis=0)
    center0 = 0.5 * (lo + hi)
    pts = surface.vertices
    if passes:
        pts = np.concatenate([pts] + [p.points for p in passes])
    d = pts - center0
    u, v = d @ right, d @ up
    cu, cv = 0.5 * (u.min() + u.max()), 0.5 * (v.min() + v.max())
    center = center0 + cu * right + cv * up
    hw = 0.5 * (u.max() - u.min()) * 1.06 + 1.0
    hh = 0.5 * (v.max() - v.min()) * 1.06 + 1.0
    lo_a, hi_a = aspect_limits
    if hw / hh > hi_a:
        hh = hw / hi_a
    if hw / hh < lo_a:
        hw = hh * lo_a
    return View(center, right, up, n, float(hw), float(hh))


def _pass_geometry(plan: Plan, lift: float):
    """Line segments (S, 2, 3) with a scan flag (S,), and skip points (K, 3), lifted
    ``lift`` mm along each pose's z so they sit above the surface."""
    segs, scan, skips = [], [], []
    prev_end = None
    for p in plan.passes():
        if not len(p):
            continue
        pts = p.points + lift * p.rotations()[:, :, 2]
        if prev_end is not None:
            segs.append(np.stack([prev_end, pts[0]])[None])
            scan.append(np.zeros(1, bool))
        if len(p) > 1:
            segs.append(np.stack([pts[:-1], pts[1:]], axis=1))
            scan.append(p.scan[:-1] & p.scan[1:])
        skips.append(pts[~p.scan])
        prev_end = pts[-1]
    S = np.concatenate(segs) if segs else np.zeros((0, 2, 3))
    F = np.concatenate(scan) if scan else np.zeros(0, bool)
    K = np.concatenate(skips) if skips else np.zeros((0, 3))
    return S, F, K


def render_scan_map(surface, result: CoverageResult, plan: Plan, path: str | os.PathLike, *,
                    renderer: str = "auto", width_px: int = 1280, title: str | None = None) -> str:
    """Draw the scan map of ``result`` (from judging ``plan`` on ``surface``) to a PNG.

    ``surface``: the mesh or SurfaceModel that was judged. Returns the renderer used,
    "open3d" or "matplotlib". Raises NdiError if the picture cannot be written.
    """
    return render_pictures([scan_map_picture(surface, result, plan, path, width_px=width_px, title=title)],
                           renderer)


@dataclass
class Picture:
    """One PNG to draw: its 3-D scene and how to finish it (``compose(image)`` writes
    the file from the offscreen image, or from projected triangles when it is None)."""

    scene: "Scene"
    compose: Any


def render_pictures(pictures: list[Picture], renderer: str = "auto", child: RenderChild | None = None) -> str:
    """Render every picture's scene with Open3D's offscreen renderer (one child process
    for all) and compose each; matplotlib's projection where Open3D is unavailable
    (``auto``). Returns the renderer used."""
    if renderer not in RENDERERS:
        raise NdiError(f"unknown renderer {renderer!r}", f"use one of {', '.join(RENDERERS)}")
    images, used = None, "matplotlib"
    if renderer in ("auto", "open3d") and pictures:
        images, why = render_open3d([p.scene for p in pictures], child)
        if images is not None:
            used = "open3d"
        elif renderer == "open3d":
            raise NdiError(f"the Open3D offscreen renderer failed: {why}",
                           "use --renderer matplotlib, or install Mesa's EGL/GL drivers (libegl-mesa0, libgl1-mesa-dri)")
        else:
            log.warning("Open3D offscreen renderer unavailable (%s); drawing with matplotlib", why)
    for k, p in enumerate(pictures):
        p.compose(images[k] if images is not None else None)
    return used


def scan_map_picture(surface, result: CoverageResult, plan: Plan, path: str | os.PathLike, *,
                     width_px: int = 1280, title: str | None = None) -> Picture:
    """The scan map of ``result`` on ``surface`` as a :class:`Picture` for ``path``."""
    sm = as_surface(surface)
    if len(result.tri_pass_count) != sm.n_triangles:
        raise ValueError("result does not belong to this surface (triangle counts differ)")
    view = choose_view(sm, plan)
    colors = triangle_colors(result.tri_pass_count)
    lift = 0.004 * max(view.half_w, view.half_h)
    segs, seg_scan, skips = _pass_geometry(plan, lift)
    px_w = int(width_px)
    px_h = int(round(px_w * view.half_h / view.half_w))
    scene = Scene(sm.vertices, sm.triangles, colors, segs, _line_colors(seg_scan), skips, view, px_w, px_h)

    def compose(image):
        _compose(path, sm, colors, segs, seg_scan, skips, view, px_w, px_h, result, image, title)
        log.info("scan map written to %s", path)

    return Picture(scene, compose)


def _line_colors(seg_scan: np.ndarray) -> np.ndarray:
    return np.where(np.asarray(seg_scan, dtype=bool)[:, None], SCAN_LINE, TRANSIT_LINE).reshape(-1, 3)


@dataclass
class Scene:
    """What one offscreen picture shows (mm, base frame): triangles with flat colours
    (T, 3) in 0–1, thick lines ``segs`` (S, 2, 3) with colours (S, 3), marks at
    ``skips`` (K, 3), seen by ``view`` at ``px_w`` × ``px_h`` pixels."""

    vertices: np.ndarray
    triangles: np.ndarray
    colors: np.ndarray
    segs: np.ndarray
    seg_colors: np.ndarray
    skips: np.ndarray
    view: View
    px_w: int
    px_h: int


def draw_surface(ax, view: View, vertices: np.ndarray, triangles: np.ndarray, colors: np.ndarray, image) -> None:
    """Into matplotlib axes ``ax``: the offscreen ``image``, or (None) the triangles
    projected by ``view`` with their flat ``colors``, the far ones first."""
    ext = [-view.half_w, view.half_w, -view.half_h, view.half_h]
    if image is not None:
        ax.imshow(image, extent=ext, origin="upper", interpolation="nearest")
        return
    from matplotlib.collections import PolyCollection

    tv = view.project(vertices[triangles].reshape(-1, 3)).reshape(-1, 3, 3)
    order = np.argsort(tv[:, :, 2].mean(axis=1), kind="stable")  # far first
    ax.add_collection(PolyCollection(tv[order, :, :2], facecolors=colors[order], edgecolors=colors[order],
                                     linewidths=0.3, antialiaseds=False))


def _compose(path, sm, colors, segs, seg_scan, skips, view, px_w, px_h, result, image, title):
    """Final PNG with matplotlib (Agg): the 3-D image or projected triangles, legend, figures."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    dpi = 100
    fig = Figure(figsize=(px_w / dpi, px_h / dpi + 1.4), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_axes([0.07, 1.2 / (px_h / dpi + 1.4), 0.9, (px_h / dpi) / (px_h / dpi + 1.4) * 0.92])
    ext = [-view.half_w, view.half_w, -view.half_h, view.half_h]
    draw_surface(ax, view, sm.vertices, sm.triangles, colors, image)
    if image is None:
        if len(segs):
            s2 = view.project(segs.reshape(-1, 3))[:, :2].reshape(-1, 2, 2)
            ax.add_collection(LineCollection(s2[~seg_scan], colors=[TRANSIT_LINE], linewidths=1.0, linestyles="dashed"))
            ax.add_collection(LineCollection(s2[seg_scan], colors=[SCAN_LINE], linewidths=1.2))
        if len(skips):
            k2 = view.project(skips)
            ax.scatter(k2[:, 0], k2[:, 1], s=22, color=ORANGE, edgecolors="black", linewidths=0.4, zorder=5)
    ax.set_xlim(ext[0], ext[1])
    ax.set_ylim(ext[2], ext[3])
    ax.set_aspect("equal")
    ax.set_facecolor("white")
    if view.is_top:
        ax.set_xlabel(f"x − {view.center[0]:.1f} (mm, base frame)")
        ax.set_ylabel(f"y − {view.center[1]:.1f} (mm)")
    else:
        ax.set_xlabel("u (mm, view plane)")
        ax.set_ylabel("v (mm, view plane)")
    d = result.to_dict()
    edge = "n/a" if d["edge_coverage"] is None else f"{100 * d['edge_coverage']:.1f} %"
    summary = (f"coverage {100 * d['coverage']:.1f} %   edge {edge}   redundant {100 * d['redundant']:.1f} %   "
               f"{d['passes']} passes   scan {d['scan_length_mm']:.0f} mm   transit {d['transit_length_mm']:.0f} mm   "
               f"time {d['inspection_time_s']:.1f} s")
    ax.set_title((title + "\n" if title else "") + summary, fontsize=10)
    handles = [Patch(color=GREEN, label="inspected by one pass"), Patch(color=BLUE, label="by several passes"),
               Patch(color=RED, label="never inspected"),
               Line2D([], [], color=SCAN_LINE, label="inspecting move"),
               Line2D([], [], color=TRANSIT_LINE, linestyle="solid" if image is not None else "dashed",
                      label="skip-ahead / transit"),
               Line2D([], [], marker="o", color="none", markerfacecolor=ORANGE, markeredgecolor="black",
                      label="skip-ahead point")]
    fig.legend(handles=handles, loc="lower center", ncol=6, fontsize=8, frameon=False)
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=dpi, metadata={"Software": None})
    except OSError as e:
        raise NdiError(f"cannot write the scan map {path}: {e.strerror or e}", "check that the folder is writable") from None

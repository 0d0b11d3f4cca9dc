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
  prints to stdout never reach the caller, under a watchdog with one retry.
- ``matplotlib``: Agg, painter's algorithm on the projected triangles; always works.

``renderer="auto"`` tries Open3D and falls back to matplotlib with a logged warning;
the one used is logged and returned.
"""

from __future__ import annotations

import logging
import os
import json
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from typing import Any
from pathlib import Path

import numpy as np

from .atomic import atomic_path
from .coverage import CoverageResult, SurfaceModel, as_surface
from .errors import NdiError
from .palette import BLUE, GREEN, ORANGE, RED, SCAN_LINE, TRANSIT_LINE, triangle_colors  # noqa: F401
from .types import Plan

log = logging.getLogger(__name__)

RENDERERS = ("auto", "open3d", "matplotlib")
_CHILD_TIMEOUT_S = 60          # hard limit on the render child, s, on top of the watchdog
_WATCHDOG_BASE_S = 20.0        # the child's render must finish within base + per 100k triangles
_WATCHDOG_PER_100K_S = 10.0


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


def render_env() -> dict[str, str]:
    """The environment of a headless Open3D render: EGL on Mesa's surfaceless platform
    (needs no X server; without it EGL looks for a display and fails with
    "eglInitialize failed"), unless the caller chose a platform."""
    env = dict(os.environ)
    env.setdefault("EGL_PLATFORM", "surfaceless")
    return env


#: the line a serving render child writes after each job (stdout also carries the
#: library's own prints, so the answer is told apart by it)
_DONE = "@@ndi-render-done "


class RenderChild:
    """A render child started ahead of its work (:func:`start_render_child`): Python,
    Open3D and its renderer load while the job meshes and plans, and the pictures are
    sent to it when they are ready (:func:`render_open3d`), in one or more batches (the
    plan's pictures while the job judges, the scan map after); its renderers are kept
    from one batch to the next. One batch at a time (a lock). :meth:`close` ends it
    (its stdin closing ends it too, if the parent dies)."""

    def __init__(self, proc: subprocess.Popen, stderr_file):
        import queue
        import threading

        self.proc = proc
        self._stderr = stderr_file
        self._lock = threading.Lock()
        self._lines: "queue.Queue[str | None]" = queue.Queue()
        self._reader = threading.Thread(target=self._read, name="render-child-stdout", daemon=True)
        self._reader.start()

    def _read(self) -> None:
        try:
            for line in self.proc.stdout:
                self._lines.put(line)
        except (OSError, ValueError):
            pass
        self._lines.put(None)

    def _stderr_text(self, start: int) -> str:
        try:
            self._stderr.seek(start)
            return self._stderr.read().decode("utf-8", "replace")
        except (OSError, ValueError):
            return ""

    def alive(self) -> bool:
        return self.proc.poll() is None

    def render(self, watchdog_s: float, pairs: list[str], timeout_s: float) -> tuple[int | None, str]:
        """Send one batch of scene/PNG pairs and wait for it: (0, stderr) when rendered,
        (exit code, stderr) when the child ended on it (its watchdog: a frame that never
        completed), (None, why) when it cannot be used."""
        import queue
        import time

        with self._lock:
            if self.proc.poll() is not None:
                return None, f"the warm render child had exited ({self.proc.returncode})"
            try:
                start = os.fstat(self._stderr.fileno()).st_size
            except (OSError, ValueError):
                start = 0
            try:
                self.proc.stdin.write(json.dumps({"watchdog_s": watchdog_s, "pairs": pairs}) + "\n")
                self.proc.stdin.flush()
            except (OSError, ValueError) as e:
                return None, f"the warm render child failed: {e}"
            deadline = time.monotonic() + timeout_s
            while True:
                try:
                    line = self._lines.get(timeout=max(0.0, deadline - time.monotonic()))
                except queue.Empty:
                    self.proc.kill()
                    self.proc.wait()
                    return None, f"the warm render child timed out after {timeout_s:.0f} s"
                if line is None:                                   # it ended
                    code = self.proc.wait()
                    return code, self._stderr_text(start)
                if line.startswith(_DONE):
                    code = int(json.loads(line[len(_DONE):]).get("code", 1))
                    return code, self._stderr_text(start)

    def close(self) -> None:
        """End the child: on end of input when idle, killed when a batch is still being
        rendered (a job that stopped: its pictures are not wanted)."""
        idle = self._lock.acquire(blocking=False)
        try:
            if self.proc.poll() is None:
                try:
                    if not idle:
                        raise OSError("busy")
                    self.proc.stdin.close()           # a serving child exits on end of input
                    self.proc.wait(timeout=10)
                except (OSError, ValueError, subprocess.TimeoutExpired):
                    self.proc.kill()
                    self.proc.wait()
            if idle:
                for f in (self.proc.stdin, self.proc.stdout):
                    if f is not None and not f.closed:
                        try:
                            f.close()
                        except OSError:
                            pass
                self._reader.join(timeout=5)
                self._stderr.close()
        finally:
            if idle:
                self._lock.release()


def start_render_child() -> RenderChild | None:
    """A render child loading Open3D now, for pictures drawn later (None if it cannot
    be started: the pictures then start their own)."""
    stderr_file = tempfile.TemporaryFile(prefix="ndi-render-child-")
    try:
        proc = subprocess.Popen([sys.executable, "-m", "ndi_studio.scanmap_render", "--serve", str(os.getpid())],
                                env=render_env(),
                                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=stderr_file, text=True)
    except OSError as e:
        stderr_file.close()
        log.debug("no warm render child: %s", e)
        return None
    return RenderChild(proc, stderr_file)


def render_open3d(scenes: list[Scene], child: RenderChild | None = None) -> tuple[list[np.ndarray] | None, str]:
    """Render every scene with Open3D's offscreen renderer in one child process;
    ((H, W, 3) uint8 images, "") or (None, reason).

    The child arms a watchdog; if it fires (a render that never completes) the render
    is retried once before giving up. ``child``: a render child started earlier
    (:func:`start_render_child`) for the first attempt; a fresh one otherwise.
    """
    n_tri = sum(len(sc.triangles) for sc in scenes)
    watchdog_s = _WATCHDOG_BASE_S + _WATCHDOG_PER_100K_S * n_tri / 1e5
    why = ""
    with tempfile.TemporaryDirectory(prefix="ndi-scanmap-") as tmp:
        pairs = []
        for k, sc in enumerate(scenes):
            scene_npz, out_png = Path(tmp) / f"scene{k}.npz", Path(tmp) / f"render{k}.png"
            v = sc.view
            np.savez(scene_npz, vertices=sc.vertices, triangles=sc.triangles, colors=sc.colors, segs=sc.segs,
                     seg_colors=sc.seg_colors, skips=sc.skips, center=v.center, right=v.right, up=v.up,
                     toward=v.toward, half=np.array([v.half_w, v.half_h]), size=np.array([sc.px_w, sc.px_h]))
            pairs += [str(scene_npz), str(out_png)]
        cmd = [sys.executable, "-m", "ndi_studio.scanmap_render", f"{watchdog_s:.1f}", *pairs]
        env = render_env()
        for attempt in (1, 2):
            if attempt == 1 and child is not None and child.alive():
                code, err = child.render(watchdog_s, pairs, _CHILD_TIMEOUT_S + 3 * watchdog_s)
                if code is None:
                    log.debug("warm render child: %s; starting a fresh one", err)
                    code, err = _fresh_child(cmd, env, _CHILD_TIMEOUT_S + 3 * watchdog_s)
            else:
                code, err = _fresh_child(cmd, env, _CHILD_TIMEOUT_S + 3 * watchdog_s)
            if code is None:
                why = err
                break
            proc = subprocess.CompletedProcess(cmd, code, "", err)
            for line in proc.stderr.splitlines() + proc.stdout.splitlines():
                if line.startswith("scanmap:") or "resolved backend" in line:
                    log.debug("open3d child (attempt %d): %s", attempt, line)
            pngs = [Path(x) for x in pairs[1::2]]
            if proc.returncode == 0 and all(p.exists() for p in pngs):
                import matplotlib.image as mpimg

                out = []
                for p in pngs:
                    img = mpimg.imread(p)
                    if img.dtype != np.uint8:
                        img = np.clip(np.round(img * 255), 0, 255).astype(np.uint8)
                    out.append(img[:, :, :3])
                return out, ""
            hung = "Timeout (" in proc.stderr
            tail = (proc.stderr.strip().splitlines() or proc.stdout.strip().splitlines() or ["no output"])[-1]
            why = (f"the render did not finish within {watchdog_s:.0f} s" if hung
                   else f"exit status {proc.returncode}: {tail}")
            if not hung:
                break
            log.info("Open3D render attempt %d did not finish; %s", attempt,
                     "retrying" if attempt == 1 else "giving up")
    return None, why


def _fresh_child(cmd: list[str], env: dict[str, str], timeout_s: float) -> tuple[int | None, str]:
    """Run a render child for one job: (exit code, stderr), or (None, why) on a timeout."""
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, stdin=subprocess.DEVNULL, env=env, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return None, f"timed out after {timeout_s:.0f} s"
    return proc.returncode, (proc.stderr or "") + (proc.stdout or "")


def _serve() -> int:
    """Child-process entry of a warm render child: load Open3D's renderer, then render
    each job read from stdin (a JSON line: the watchdog and the scene/PNG pairs),
    answering each with a line ``@@ndi-render-done {"code": N}`` on stdout, until the
    end of input. A job's watchdog ends the process (the parent sees it end)."""
    from .lifeline import die_with_parent

    die_with_parent(int(sys.argv[2]))          # a kill -9 of the job ends it too, even mid-import
    import open3d.visualization.rendering  # noqa: F401  (the slow part: loaded while the parent works)

    renderers: dict = {}
    for line in sys.stdin:
        if not line.strip():
            continue
        job = json.loads(line)
        code = _child_render(float(job["watchdog_s"]), *job["pairs"], renderers=renderers)
        sys.stdout.write("\n" + _DONE + json.dumps({"code": code}) + "\n")
        sys.stdout.flush()
    renderers.clear()
    return 0


def _child_render(watchdog_s: float, *pairs: str, renderers: dict | None = None) -> int:
    """Child-process entry: render each prepared scene (``scene.npz out.png`` pairs) with
    Open3D, one after the other in one process.

    Uses Filament's OffscreenRenderer (EGL surfaceless on Mesa: no display),
    orthographic, unlit flat vertex colours. A
    faulthandler watchdog (GIL-free) ends the process if a frame never completes.
    """
    import faulthandler

    faulthandler.dump_traceback_later(watchdog_s, exit=True)
    own = renderers is None
    renderers = {} if own else renderers
    try:
        for scene_npz, out_png in zip(pairs[0::2], pairs[1::2]):
            code = _child_render_one(scene_npz, out_png, renderers)
            if code:
                return code
    finally:
        faulthandler.cancel_dump_traceback_later()
        if own:
            renderers.clear()
    return 0


def _child_render_one(scene_npz: str, out_png: str, renderers: dict | None = None) -> int:
    """Render one prepared scene into ``out_png``. ``renderers``: the child's
    OffscreenRenderers by picture size, reused from one scene to the next (a new one
    costs its first frame again: on llvmpipe about 0.6 s against 0.33 s for a
    300,000-triangle scene)."""
    import time

    import open3d as o3d
    import open3d.visualization.rendering as rendering

    d = np.load(scene_npz)
    V, T, C = d["vertices"], d["triangles"], d["colors"]
    px_w, px_h = (int(v) for v in d["size"])
    half_w, half_h = (float(v) for v in d["half"])
    center, toward, up = d["center"], d["toward"], d["up"]
    t0 = time.monotonic()
    # unshared vertices so each triangle keeps its own flat colour; each drawn once,
    # wound to face the viewer (the view is orthographic) so that back-face culling,
    # were it on, would drop none (drawing both windings instead: twice the work, the
    # same pixels)
    tv = V[T]
    away = np.cross(tv[:, 1] - tv[:, 0], tv[:, 2] - tv[:, 0]) @ toward < 0.0
    tv[away] = tv[away][:, ::-1]
    tv = tv.reshape(-1, 3)
    idx = np.arange(len(tv)).reshape(-1, 3).astype(np.int32)
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(tv), o3d.utility.Vector3iVector(idx))
    mesh.vertex_colors = o3d.utility.Vector3dVector(np.repeat(C, 3, axis=0))
    geoms = [mesh]
    segs = d["segs"]
    if len(segs):  # thick lines as flat ribbons facing the camera
        ribbon = _ribbons(segs, toward, 0.0025 * max(half_w, half_h))
        ribbon.vertex_colors = o3d.utility.Vector3dVector(np.repeat(d["seg_colors"], 4, axis=0))
        geoms.append(ribbon)
    skips = d["skips"]
    if len(skips):
        ball = o3d.geometry.TriangleMesh.create_sphere(radius=0.012 * max(half_w, half_h), resolution=8)
        bv, bt = np.asarray(ball.vertices), np.asarray(ball.triangles)
        mv = (skips[:, None, :] + bv[None]).reshape(-1, 3)
        mt = (bt[None] + (np.arange(len(skips)) * len(bv))[:, None, None]).reshape(-1, 3)
        marks = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(mv), o3d.utility.Vector3iVector(mt.astype(np.int32)))
        marks.paint_uniform_color(ORANGE)
        geoms.append(marks)
    renderers = {} if renderers is None else renderers
    r = renderers.get((px_w, px_h))
    if r is None:
        r = renderers[(px_w, px_h)] = rendering.OffscreenRenderer(px_w, px_h)
    r.scene.clear_geometry()
    r.scene.view.set_post_processing(False)   # no tone mapping: the palette's exact colours
    r.scene.set_background([1.0, 1.0, 1.0, 1.0])
    mat = rendering.MaterialRecord()
    mat.shader = "defaultUnlit"
    for k, g in enumerate(geoms):
        r.scene.add_geometry(f"g{k}", g, mat)
    # orthographic, looking against ``toward`` at the view's centre; the depth range
    # spans everything drawn, with a margin
    allv = np.concatenate([np.asarray(g.vertices) for g in geoms])
    depth = (allv - center) @ toward
    margin = 1.0 + 0.01 * float(np.ptp(depth))
    eye = center + (float(depth.max()) + margin) * toward
    far = float(depth.max() - depth.min()) + 2 * margin
    r.scene.camera.set_projection(rendering.Camera.Projection.Ortho, -half_w, half_w, -half_h, half_h,
                                  0.5 * margin, far)
    r.scene.camera.look_at(center, eye, up)
    img = np.asarray(r.render_to_image())
    print(f"scanmap: rendered {len(T)} triangles in {time.monotonic() - t0:.2f} s", file=sys.stderr, flush=True)
    if img.shape[:2] != (px_h, px_w):
        print(f"scanmap: image is {img.shape}, expected {(px_h, px_w)}", file=sys.stderr)
        return 4
    out = o3d.geometry.Image(np.ascontiguousarray(img[:, :, :3]))
    return 0 if o3d.io.write_image(out_png, out) else 1


def _ribbons(segs: np.ndarray, toward: np.ndarray, half_width: float):
    """Segments (S, 2, 3) → a TriangleMesh of S quads (4 vertices each, both windings)."""
    import open3d as o3d

    a, b = segs[:, 0], segs[:, 1]
    side = np.cross(toward, b - a)
    n = np.linalg.norm(side, axis=1, keepdims=True)
    side = np.where(n > 0, side / np.where(n > 0, n, 1.0), 0.0) * half_width
    v = np.stack([a - side, a + side, b + side, b - side], axis=1).reshape(-1, 3)
    base = (np.arange(len(segs)) * 4)[:, None]
    quad = np.array([[0, 1, 2], [0, 2, 3], [2, 1, 0], [3, 2, 0]])
    t = (base[:, None, :] + quad[None]).reshape(-1, 3)
    return o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(t.astype(np.int32)))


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


if __name__ == "__main__":  # child process of render_open3d
    sys.exit(_serve() if sys.argv[1:2] == ["--serve"] else _child_render(float(sys.argv[1]), *sys.argv[2:]))

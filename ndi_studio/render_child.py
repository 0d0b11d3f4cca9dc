"""Open3D's offscreen renderer in a child process, for the scan map and the report's
pictures (:mod:`.scanmap_render`, :mod:`.report_pictures`).

Filament's ``OffscreenRenderer`` (Open3D 0.19, Filament's OpenGL backend) on an EGL
surfaceless context (Mesa's llvmpipe: no display needed), orthographic, unlit, no
post-processing, so the palette's colours come out exact. It runs in a child process
(``python -m ndi_studio.render_child``) so that a missing driver (which can abort the
process) or the library's prints to stdout never reach the caller, under a watchdog
with one retry: started for one batch of scenes, or ahead of its work and kept
(:class:`RenderChild`, :func:`start_render_child`). A scene is a
:class:`~ndi_studio.scanmap_render.Scene` (mm, base frame), sent as ``.npz``; each
picture comes back as a PNG.
"""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from .palette import ORANGE

log = logging.getLogger(__name__)

_CHILD_TIMEOUT_S = 60          # hard limit on the render child, s, on top of the watchdog
_WATCHDOG_BASE_S = 20.0        # the child's render must finish within base + per 100k triangles
_WATCHDOG_PER_100K_S = 10.0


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
        proc = subprocess.Popen([sys.executable, "-m", "ndi_studio.render_child", "--serve", str(os.getpid())],
                                env=render_env(),
                                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=stderr_file, text=True)
    except OSError as e:
        stderr_file.close()
        log.debug("no warm render child: %s", e)
        return None
    return RenderChild(proc, stderr_file)


def render_open3d(scenes: list, child: RenderChild | None = None) -> tuple[list[np.ndarray] | None, str]:
    """Render every scene (:class:`~ndi_studio.scanmap_render.Scene`) with Open3D's
    offscreen renderer in one child process;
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
        cmd = [sys.executable, "-m", "ndi_studio.render_child", f"{watchdog_s:.1f}", *pairs]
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


if __name__ == "__main__":  # child process of render_open3d
    sys.exit(_serve() if sys.argv[1:2] == ["--serve"] else _child_render(float(sys.argv[1]), *sys.argv[2:]))

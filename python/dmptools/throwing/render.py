"""Offscreen rendering of a simulated throw to PNG frames or an animated GIF.

Needs an OpenGL backend for MuJoCo's offscreen renderer: set ``MUJOCO_GL=egl`` (or ``osmesa``)
before Python starts. The simulation never depends on it.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from dmptools.fileio import atomic_file
from dmptools.throwing.sim import ThrowSimulator


def render_throw(sim: ThrowSimulator, t, q, qd, out: str | os.PathLike, target=None, fps: int = 25,
                 size: tuple[int, int] = (360, 640)) -> list[Path]:
    """Simulates the throw and writes ``out``: an animated GIF if it ends in .gif, else a folder of
    PNG frames. Returns the files written. The camera looks at the plane of the throw from the side."""
    import mujoco
    from PIL import Image

    out = Path(out)
    try:
        renderer = mujoco.Renderer(sim.model, *size)
    except Exception as e:  # no OpenGL context: say how to get one
        raise RuntimeError(f"offscreen rendering is unavailable ({e}); set MUJOCO_GL=egl or MUJOCO_GL=osmesa "
                           "before starting Python") from e
    camera = mujoco.MjvCamera()
    camera.lookat[:] = [1.2, 0.0, 0.9]
    camera.distance, camera.azimuth, camera.elevation = 5.0, 90.0, -5.0
    every = max(1, int(round(1.0 / (fps * sim.timestep))))
    frames = []

    def grab(k: int) -> None:
        if k % every == 0:
            renderer.update_scene(sim.data, camera)
            frames.append(renderer.render().copy())

    sim.throw(t, q, qd, target=target, on_step=grab)
    renderer.close()
    images = [Image.fromarray(np.asarray(f)) for f in frames]
    if out.suffix.lower() == ".gif":
        buf = io.BytesIO()
        images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
        with atomic_file(out) as f:
            f.write(buf.getvalue())
        return [out]
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for i, img in enumerate(images):
        buf = io.BytesIO()
        img.save(buf, format="PNG")
        with atomic_file(out / f"frame_{i:04d}.png") as f:
            f.write(buf.getvalue())
        written.append(out / f"frame_{i:04d}.png")
    return written

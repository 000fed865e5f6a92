"""Watch a run: the arm of a scenario moving in MuJoCo's viewer, or as an animated GIF.

blfcontrol simulates the scenario (any path, any plant); its joint positions ``q(t)`` are then
played back on the MuJoCo model that blfcontrol generates for the arm
(:func:`blfcontrol.models.mujoco_plant.mjcf_from_arm`: a capsule per link and a sphere at each
centre of mass, for the eye only: they make no contact and carry no mass). The playback only
sets the joint positions; it simulates nothing.

    python examples/watch_in_mujoco.py ur5                      # MuJoCo's viewer, in real time
    python examples/watch_in_mujoco.py panda --duration 5 --gif panda.gif
    MUJOCO_GL=egl python examples/watch_in_mujoco.py ur5 --gif ur5.gif   # a machine with no display

The viewer needs a display (on macOS, run it with ``mjpython``); ``--gif`` needs none where
MuJoCo's off-screen renderer has an OpenGL (``MUJOCO_GL=egl`` on a Linux server with a GPU
driver or Mesa's EGL).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import blfcontrol as bc
from blfcontrol.models.mujoco_plant import mjcf_from_arm
from blfcontrol.plants import mujoco_source


def playback_model(sc: bc.Scenario):  # noqa: ANN201
    """The generated MuJoCo model of the scenario's arm, lit for looking at."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(mjcf_from_arm(mujoco_source(sc.robot)))
    model.vis.headlight.ambient[:] = 0.5
    model.vis.headlight.diffuse[:] = 0.6
    return model


def frames(result: bc.SimResult, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """The run at ``fps`` frames a second: frame times and the joint positions there (linear
    interpolation between the logged samples)."""
    if fps <= 0:
        raise ValueError(f"fps = {fps}: give a positive frame rate")
    times = np.arange(result.t[0], result.t[-1] + 0.5 / fps, 1.0 / fps)
    times = times[times <= result.t[-1]]
    qs = np.column_stack([np.interp(times, result.t, result.q[:, i]) for i in range(result.n)])
    return times, qs


def show(model, times: np.ndarray, qs: np.ndarray) -> None:  # noqa: ANN001
    """Play the frames in MuJoCo's passive viewer at the run's own pace (close it to stop)."""
    import mujoco
    import mujoco.viewer

    data = mujoco.MjData(model)
    with mujoco.viewer.launch_passive(model, data) as viewer:
        start = time.monotonic()
        for t, q in zip(times, qs):
            if not viewer.is_running():
                return
            data.qpos[:] = q
            mujoco.mj_kinematics(model, data)
            viewer.sync()
            time.sleep(max(0.0, (t - times[0]) - (time.monotonic() - start)))


def write_gif(model, times: np.ndarray, qs: np.ndarray, path: Path, size: tuple[int, int] = (480, 360)) -> Path:  # noqa: ANN001
    """The frames rendered off-screen (MuJoCo's renderer, its default free camera framing the
    whole arm) into an animated GIF that plays at the run's pace."""
    import mujoco
    from PIL import Image

    data = mujoco.MjData(model)
    camera = mujoco.MjvCamera()
    mujoco.mjv_defaultFreeCamera(model, camera)
    images = []
    with mujoco.Renderer(model, height=size[1], width=size[0]) as renderer:
        for q in qs:
            data.qpos[:] = q
            mujoco.mj_kinematics(model, data)
            renderer.update_scene(data, camera=camera)
            images.append(Image.fromarray(renderer.render()))
    step_ms = 1000.0 * float(np.mean(np.diff(times))) if len(times) > 1 else 100.0
    images[0].save(path, save_all=True, append_images=images[1:], duration=round(step_ms), loop=0)
    return path


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", nargs="?", default="ur5", help="a bundled scenario's name or a scenario file")
    ap.add_argument("--duration", type=float, default=None, help="simulated time [s] (default: the scenario's)")
    ap.add_argument("--fps", type=float, default=25.0, help="frames a second of the playback")
    ap.add_argument("--gif", type=Path, default=None, help="write an animated GIF here instead of opening the viewer")
    args = ap.parse_args(argv)
    sc = bc.load_scenario(args.scenario)
    if args.duration is not None:
        sc = sc.replace(duration=args.duration)
    result = bc.simulate(sc)
    print(repr(result))
    model = playback_model(sc)
    times, qs = frames(result, args.fps)
    if args.gif is not None:
        print(f"wrote {write_gif(model, times, qs, args.gif)} ({len(times)} frames)")
    else:
        show(model, times, qs)
    return {"result": result, "model": model, "times": times, "qs": qs}


if __name__ == "__main__":
    main()

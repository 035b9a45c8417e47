"""One simulated grasp-and-drop capture of a garment: MuJoCo flex cloth, rendered depth.

The garment (front and back joined at the seams, or one layer for a towel) lies on a table
(folded at most once, turned at random), a gripper grasps a random front vertex near its
centre, lifts it to about 1 m, holds it, and lets it fall back. Bending springs
keep a hanging garment's width. Mass alone would change nothing (gravity, inertia and the
inextensible edges all scale with it), so each vertex also feels quadratic air drag that does
not: light garments fall slower and swing less freely.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from garnet_viz.data.synth.garments import Garment
from garnet_viz.data.synth.gl import offscreen_backend
from garnet_viz.data.synth.mesh import GarmentMesh, garment_mesh

os.environ["MUJOCO_GL"] = offscreen_backend()
import mujoco  # noqa: E402  (MUJOCO_GL must be set before the import)

# Recorded in simulation.json: a folder written by another version is not resumed.
# 2: bending springs, at most one fold on the table, grasps near the garment's centre.
# 3: front and back layers joined at the seams (sleeves and legs are tubes), grasped on
#    the front.
# 4: grasped among the 20% of front vertices nearest the centre.
# 5: among the 10% nearest.
# 6: the camera 1.3 m from the table, so a garment lying on it is in the frame.
# 7: lifted from 0.3 s to 1.5 s, so frames 16-35 all show it held at 1 m.
# (What each version changed from the one before: docs/research/simulator.md.)
SIMULATOR_VERSION = 7
FPS = 10
TIMESTEP = 0.004
LIFT_HEIGHT = 1.0
# The camera stands in front of the table like the paper's Xtion, above it and looking a
# little down, so that the garment lying on the table and hanging from 1 m fit the view.
# (At 1.0 m, versions 1-5, the table's near half was below the frame: 98% of the frames
# before the lift touched its bottom edge, and the early stop decides from those frames.)
CAMERA_POS = (0.0, -1.3, 0.75)
CAMERA_TARGET = (0.0, 0.0, 0.42)
CAMERA_FOVY = 60.0


@dataclass(frozen=True)
class CaptureFrames:
    """Rendered frames of one capture: depth in metres (0 = background) and grey 0..1."""

    depth: np.ndarray  # (T, H, W) float32
    grey: np.ndarray  # (T, H, W) float32
    lowest_z: np.ndarray  # (T,) height of the garment's lowest vertex, metres
    mean_z: np.ndarray  # (T,) mean height of its vertices, metres
    grasp_vertex: int


def crumple(points: np.ndarray, rng: np.random.Generator, thickness: float) -> np.ndarray:
    """Fold the flat garment over at most one random line (isometric, so edge lengths hold),
    then turn it: it lies on the table roughly spread, its outline visible."""
    out = points.copy()
    for _ in range(rng.integers(0, 2)):
        angle = rng.uniform(0, np.pi)
        normal = np.array([np.cos(angle), np.sin(angle)])
        offset = rng.uniform(-0.3, 0.3) * np.ptp(out[:, :2] @ normal)
        side = out[:, :2] @ normal - (out[:, :2].mean(0) @ normal + offset)
        flip = side > 0
        out[flip, :2] -= 2 * side[flip, None] * normal
        out[flip, 2] += 3 * thickness + out[:, 2].max()
    turn = rng.uniform(0, 2 * np.pi)
    rotation = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
    out[:, :2] = (out[:, :2] - out[:, :2].mean(0)) @ rotation.T
    out[:, :2] += rng.uniform(-0.08, 0.08, 2)
    out[:, 2] += thickness + 0.005
    return out


GRASP_SHARE = 0.1


def grasp_vertex(points: np.ndarray, rng: np.random.Generator, reachable=None) -> int:
    """A random vertex among the 10% of the ``reachable`` vertices (default: all) nearest
    the flat garment's centre, where a gripper reaching into a spread garment lands; an edge
    grasp hangs most garments as the same narrow ribbon (measured in docs/research/simulator.md)."""
    reachable = np.arange(len(points)) if reachable is None else np.asarray(reachable)
    distance = np.linalg.norm(points[reachable, :2] - points[:, :2].mean(0), axis=1)
    keep = max(1, round(GRASP_SHARE * len(reachable)))
    return int(rng.choice(reachable[np.argsort(distance, kind="stable")[:keep]]))


def _camera_xyaxes() -> str:
    forward = np.subtract(CAMERA_TARGET, CAMERA_POS)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0, 0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return " ".join(f"{v:.5f}" for v in (*right, *up))


def scene_xml(garment: Garment, points: np.ndarray, triangles: np.ndarray, size) -> str:
    """The MJCF of table, camera, gripper and cloth. The table is in geom group 3, hidden
    from the camera, so every rendered pixel that is not background is the garment."""
    mass = garment.grams / 1000.0
    point_text = " ".join(f"{v:.5f}" for v in points.ravel())
    element_text = " ".join(str(int(v)) for v in triangles.ravel())
    width, height = size
    g = garment.grey
    return f"""
<mujoco model="grasp_and_drop">
  <option timestep="{TIMESTEP}" integrator="implicitfast"/>
  <visual>
    <global offwidth="{max(width, 64)}" offheight="{max(height, 64)}"/>
    <quality shadowsize="0"/>
    <headlight ambient="0.25 0.25 0.25" diffuse="0.6 0.6 0.6"/>
  </visual>
  <worldbody>
    <light pos="0.6 -1.2 2.0" dir="-0.3 0.6 -1"/>
    <geom name="table" type="plane" size="2 2 0.1" group="3" friction="0.8 0.01 0.001"/>
    <camera name="front" pos="{" ".join(map(str, CAMERA_POS))}" xyaxes="{_camera_xyaxes()}"
            fovy="{CAMERA_FOVY}"/>
    <body name="gripper" mocap="true" pos="0 0 0"/>
    <flexcomp name="cloth" type="direct" dim="2" radius="{garment.thickness_m:.4f}"
              mass="{mass:.5f}" point="{point_text}" element="{element_text}"
              rgba="{g} {g} {g} 1">
      <edge equality="true" damping="{garment.edge_damping}"/>
      <contact selfcollide="none" condim="3" solref="0.01 1" friction="0.8 0.01 0.001"/>
    </flexcomp>
  </worldbody>
  <equality>
    <connect name="grasp" body1="gripper" body2="cloth_0" anchor="0 0 0" active="false"/>
  </equality>
</mujoco>"""


def gripper_height(t: float, duration: float, start_z: float) -> tuple[float, bool]:
    """Where the gripper is at time ``t`` and whether it holds the garment.

    Phases, as fractions of the capture (6 s at 60 frames): rest to 1/20 (0.3 s), lift to
    1/4 (1.5 s), hold to 7/12 (3.5 s), then release and fall for the rest. Frame N is at
    (N-1)/10 s, so frames 1-4 lie still, 16-35 hang (the probes' and the maps'
    "hanging" window) and the garment falls from frame 36.
    """
    rest, lift_end, release = duration / 20, duration / 4, duration * 7 / 12
    if t < rest:
        return start_z, False
    if t < lift_end:
        s = (t - rest) / (lift_end - rest)
        s = 3 * s**2 - 2 * s**3  # smooth start and stop
        return start_z + s * (LIFT_HEIGHT - start_z), True
    return LIFT_HEIGHT, t < release


def _stepper(model, data, garment: Garment, mesh: GarmentMesh):
    """One physics step with what MuJoCo's flex lacks here: quadratic air drag per vertex
    (not scaled by mass) and damped bending springs between vertices two cells apart."""
    points, pairs = mesh.points, mesh.bend_pairs
    n = len(points)
    vertex_area = garment.area_m2 * garment.layers / n
    drag = garment.drag * vertex_area
    rest = np.linalg.norm(points[pairs[:, 0]] - points[pairs[:, 1]], axis=1)
    vertex_mass = garment.grams / 1000.0 / n
    k = garment.bending * vertex_mass  # explicit springs, stable: k / m * dt^2 = 0.05 at 3,000/s^2
    c = np.sqrt(k * vertex_mass)  # half of critical damping

    def step() -> None:
        velocity = data.qvel.reshape(n, 3)
        speed = np.linalg.norm(velocity, axis=1, keepdims=True)
        force = -drag * speed * velocity
        if len(pairs):
            pos = data.xpos[2:]
            d = pos[pairs[:, 1]] - pos[pairs[:, 0]]
            length = np.linalg.norm(d, axis=1)
            u = d / np.maximum(length, 1e-9)[:, None]
            rel = np.einsum("ij,ij->i", velocity[pairs[:, 1]] - velocity[pairs[:, 0]], u)
            f = (k * (length - rest) + c * rel)[:, None] * u
            np.add.at(force, pairs[:, 0], f)
            np.add.at(force, pairs[:, 1], -f)
        data.qfrc_applied[:] = force.ravel()
        mujoco.mj_step(model, data)

    return step


def _film(model, data, step, frames: int, size) -> tuple[np.ndarray, ...]:
    """Lift, hold and drop along the gripper's path, rendering a frame every 0.1 s;
    (depth, grey, lowest vertex height, mean vertex height) per frame."""
    grasp_body = model.eq_obj2id[0]
    start_xy = data.xpos[grasp_body, :2].copy()
    start_z = float(data.xpos[grasp_body, 2])
    duration = frames / FPS
    renderer = mujoco.Renderer(model, size[1], size[0])
    option = mujoco.MjvOption()
    option.geomgroup[3] = 0
    depth = np.zeros((frames, size[1], size[0]), np.float32)
    grey = np.zeros_like(depth)
    lowest = np.zeros(frames, np.float32)
    mean = np.zeros(frames, np.float32)
    t0 = data.time
    steps_per_frame = round(1 / FPS / TIMESTEP)
    try:
        for f in range(frames):
            for _ in range(steps_per_frame if f else 0):
                z, held = gripper_height(data.time - t0, duration, start_z)
                lift = min(1.0, max(0.0, (z - start_z) / (LIFT_HEIGHT - start_z)))
                data.mocap_pos[0] = [*(start_xy * (1 - lift)), z]
                data.eq_active[0] = held
                step()
            depth[f], grey[f] = _render(renderer, data, option)
            lowest[f] = data.xpos[2:, 2].min()
            mean[f] = data.xpos[2:, 2].mean()
    finally:
        renderer.close()
    return depth, grey, lowest, mean


def simulate_capture(
    garment: Garment, rng: np.random.Generator, frames: int = 60, size=(160, 120)
) -> CaptureFrames:
    """Simulate and render one capture; deterministic for the same garment and rng state."""
    mesh = garment_mesh(garment)
    start = crumple(mesh.points, rng, garment.thickness_m)
    grasp = grasp_vertex(mesh.points, rng, mesh.front)
    model = mujoco.MjModel.from_xml_string(scene_xml(garment, start, mesh.triangles, size))
    data = mujoco.MjData(model)
    model.eq_obj2id[0] = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"cloth_{grasp}")
    model.eq_data[0, :6] = 0  # anchors at the gripper's and the grasped vertex's origins
    step = _stepper(model, data, garment, mesh)
    for _ in range(int(0.3 / TIMESTEP)):  # let the crumpled garment settle on the table
        step()
    return CaptureFrames(*_film(model, data, step, frames, size), grasp)


def _render(renderer: mujoco.Renderer, data: mujoco.MjData, option) -> tuple[np.ndarray, ...]:
    renderer.update_scene(data, "front", scene_option=option)
    rgb = renderer.render()
    renderer.enable_depth_rendering()
    renderer.update_scene(data, "front", scene_option=option)
    depth = renderer.render().copy()
    renderer.disable_depth_rendering()
    far = depth.max()
    foreground = depth < far * 0.999 if far > 0 else np.zeros(depth.shape, bool)
    depth[~foreground] = 0
    grey = rgb.astype(np.float32).mean(axis=2) / 255.0
    grey[~foreground] = 0
    return depth, grey

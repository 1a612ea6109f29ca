"""Builds the static viser scene of the Puma links 0-2 and returns the moving handles.

Scene tree (names are stable; tests and docs refer to them):

    /puma/pedestal              cylinder, base -> joint 2 column (link 0)
    /puma/link1                 cylinder along the joint-2 axis (shoulder hub, link 1)
    /puma/link1_column          cylinder joint 1 -> joint 2, only if joint 1 is above the base
    /puma/plant/link2           frame at joint 2, rotated by q_f (updated)
    /puma/plant/link2/body      box from joint 2 to the tip (solid)
    /puma/intent/link2          frame at joint 2, rotated by q_r (updated)
    /puma/intent/link2/body     box, translucent (the ghost)
    /puma/arc                   line through the tip's reachable arc
    /puma/target                sphere at the target on the arc (updated, hidden if none)
    /puma/tau_ext               arrow of the external torque at joint 2 (updated)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import viser

from ._frame import SceneStyle
from ._geometry import ArmGeometry, Vec3, wxyz_z_along

NODE_PEDESTAL = "/puma/pedestal"
NODE_LINK1 = "/puma/link1"
NODE_LINK1_COLUMN = "/puma/link1_column"
NODE_PLANT_LINK2 = "/puma/plant/link2"
NODE_INTENT_LINK2 = "/puma/intent/link2"
NODE_BODY = "body"
NODE_ARC = "/puma/arc"
NODE_TARGET = "/puma/target"
NODE_TAU_EXT = "/puma/tau_ext"

_SAME_POINT_M = 1e-6


@dataclass(frozen=True, slots=True)
class SceneHandles:
    """The viser handles the pusher updates."""

    plant_link2: viser.FrameHandle
    intent_link2: viser.FrameHandle
    target: viser.IcosphereHandle
    tau_ext: viser.ArrowsHandle


def _distance(a: Vec3, b: Vec3) -> float:
    return float(np.linalg.norm(np.subtract(b, a)))


def _column(
    scene: viser.SceneApi, name: str, a: Vec3, b: Vec3, radius: float, style: SceneStyle
) -> None:
    """Cylinder from point a to point b [m] (viser's cylinder axis is local +z)."""
    mid = 0.5 * (np.asarray(a) + np.asarray(b))
    scene.add_cylinder(
        name,
        radius=radius,
        height=_distance(a, b),
        color=style.color_static,
        wxyz=wxyz_z_along(np.subtract(b, a)),
        position=tuple(mid),
    )


def _link2(
    scene: viser.SceneApi,
    name: str,
    geometry: ArmGeometry,
    style: SceneStyle,
    color: tuple[int, int, int],
    opacity: float | None,
    inflate: float,
) -> viser.FrameHandle:
    length = geometry.link_length_m
    frame = scene.add_frame(
        name, show_axes=False, wxyz=geometry.link_wxyz(0.0), position=geometry.joint2_m
    )
    scene.add_box(
        f"{name}/{NODE_BODY}",
        color=color,
        dimensions=(length, style.link_width_m * inflate, style.link_height_m * inflate),
        opacity=opacity,
        cast_shadow=opacity is None,
        position=(0.5 * length, 0.0, 0.0),
    )
    return frame


OBSERVER_LEGEND = (
    "**Read-only view.** Solid green: the plant (q_f) · blue ghost: the intent (q_r) ·"
    " arrow: the external torque · purple: the target."
)


def build_scene(
    server: viser.ViserServer,
    geometry: ArmGeometry,
    style: SceneStyle,
    arc_range_rad: tuple[float, float],
) -> SceneHandles:
    """Add every node of the module docstring to `server` and return the moving ones."""
    scene = server.scene
    scene.set_up_direction("+z")
    server.gui.configure_theme(show_share_button=False, show_logo=False, control_width="small")
    # Viser shows its server controls (the server URL, which carries the observer's
    # token, Dev Settings and the scene tree) whenever the panel has no GUI of its own:
    # one read-only legend keeps them folded away behind the panel's settings icon.
    server.gui.add_markdown(OBSERVER_LEGEND)
    scene.add_grid("/ground", width=2.0, height=2.0, cell_size=0.1, section_size=0.5)

    base, j1, j2 = geometry.base_m, geometry.joint1_m, geometry.joint2_m
    column_top = j1 if _distance(base, j1) > _SAME_POINT_M else j2
    _column(scene, NODE_PEDESTAL, base, column_top, style.pedestal_radius_m, style)
    scene.add_cylinder(
        NODE_LINK1,
        radius=style.hub_radius_m,
        height=style.hub_length_m,
        color=style.color_static,
        wxyz=wxyz_z_along(np.asarray(geometry.axis)),
        position=j2,
    )
    if column_top == j1 and _distance(j1, j2) > _SAME_POINT_M:
        # Joint 1 above the base and below joint 2: draw the link-1 column in world
        # coordinates (a child of /puma/link1 would inherit the hub's orientation).
        _column(scene, NODE_LINK1_COLUMN, j1, j2, style.pedestal_radius_m * 0.8, style)

    plant = _link2(scene, NODE_PLANT_LINK2, geometry, style, style.color_plant, None, 1.0)
    intent = _link2(
        scene, NODE_INTENT_LINK2, geometry, style, style.color_intent, style.ghost_opacity, 1.06
    )

    arc = geometry.arc_m(*arc_range_rad)
    scene.add_line_segments(
        NODE_ARC,
        points=np.stack([arc[:-1], arc[1:]], axis=1),
        colors=style.color_arc,
        thickness=0.004,
    )
    target = scene.add_icosphere(
        NODE_TARGET,
        radius=style.target_radius_m,
        color=style.color_target,
        position=tuple(geometry.tip_m(0.0)),
        visible=False,
    )
    tau_ext = scene.add_arrows(
        NODE_TAU_EXT,
        points=np.array([[j2, j2]], dtype=np.float32),
        colors=style.color_tau_positive,
        shaft_radius=0.015,
        head_radius=0.035,
        head_length=0.07,
        visible=False,
    )

    # Three-quarter view: the link's plane of motion from its side, turned far
    # enough that the torque arrow along the joint axis is not hidden by the hub.
    look_at = np.asarray(j2) + 0.3 * np.asarray(geometry.link_vec0_m)
    side = -np.asarray(geometry.axis)
    along = np.asarray(geometry.link_vec0_m) / geometry.link_length_m
    eye = look_at + 1.05 * side + 0.95 * along + np.array([0.0, 0.0, 0.35])
    server.initial_camera.look_at = tuple(look_at)
    server.initial_camera.position = tuple(eye)
    server.initial_camera.up = (0.0, 0.0, 1.0)
    return SceneHandles(plant, intent, target, tau_ext)

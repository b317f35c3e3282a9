"""An energy site the project never saw: a wind turbine (tower, nacelle with a rotor-side front,
three blades), a solar array of tilted panel rows, a fenced substation with a transformer, a
control building with a door-side front, a battery container and a lattice met mast. Built in
code, written as GLB + sidecar to a temporary folder and loaded from there, so no built-in
scene, cache or calibration of the project has seen it (the performance issue's "unseen energy
site"). ``REQUESTS`` are sentences the oracle's rule parser reads; ``BOXES`` the objects' boxes
as built, for an independent check of the visits."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from vlmplan.scenes import SceneBuilder, save_scene

REQUESTS = (
    "first look at the control building from the front, then fly over the solar array, "
    "and finally go around the wind turbine",
    "check the transformer, then fly over the battery container",
    "look at the nacelle from the front and then go around the met mast",
)


def _box(lo, hi):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return trimesh.creation.box(hi - lo).apply_translation((lo + hi) / 2)


def _cylinder(radius, p0, p1, sections=16):
    return trimesh.creation.cylinder(radius=radius, segment=np.array([p0, p1], float), sections=sections)


def _solar_rows():
    rows = []
    tilt = trimesh.transformations.rotation_matrix(np.deg2rad(25.0), (1, 0, 0))
    for i in range(5):
        y = -50.0 + 7.0 * i
        panel = trimesh.creation.box((30.0, 3.0, 0.12))
        panel.apply_transform(tilt)
        panel.apply_translation((30.0, y, 2.0))
        legs = [_box((x - 0.1, y - 0.1, 0.0), (x + 0.1, y + 0.1, 2.0)) for x in (16.0, 30.0, 44.0)]
        rows.append(trimesh.util.concatenate([panel, *legs]))
    return trimesh.util.concatenate(rows)


def _turbine_blades(hub):
    blades = []
    for k in range(3):
        a = np.deg2rad(90.0 + 120.0 * k)
        tip = hub + np.array([0.6, 24.0 * np.cos(a), 24.0 * np.sin(a)])
        blades.append(_cylinder(0.7, hub + (0.6, 0, 0), tip, sections=8))
    return trimesh.util.concatenate(blades)


def _mast():
    legs = [_cylinder(0.15, (x, y, 0.0), (x, y, 40.0), sections=6) for x, y in ((-70.5, -40.5), (-69.5, -40.5),
                                                                               (-70.0, -39.5))]
    return trimesh.util.concatenate(legs)


BOXES = {
    "control building": (np.array([-30.0, -10.0, 0.0]), np.array([-18.0, -2.0, 5.0])),
    "transformer": (np.array([-2.0, 18.0, 0.0]), np.array([2.0, 21.0, 3.5])),
    "battery container": (np.array([-32.0, 20.0, 0.0]), np.array([-20.0, 22.5, 2.6])),
    "nacelle": (np.array([-66.0, 43.4, 58.4]), np.array([-60.0, 46.6, 61.6])),
}


def build_energy_site():
    b = SceneBuilder("energy_site")
    b.add(_box((-110, -80, -0.3), (90, 80, 0.0)), color=(105, 130, 80))
    lo, hi = BOXES["control building"]
    b.add(_box(lo, hi), color=(190, 185, 170), object="control building")
    b.add(_box((-25.0, -10.3, 0.0), (-23.0, -10.0, 2.4)), color=(60, 70, 140), object="control building")  # door
    b.add(_solar_rows(), color=(40, 60, 120), object="solar array")
    for x in (-8.0, 8.0):  # the substation's fence posts and rails (scenery)
        b.add(_box((x - 0.1, 12.0, 0.0), (x + 0.1, 27.0, 2.2)), color=(150, 150, 150))
    lo, hi = BOXES["transformer"]
    b.add(_box(lo, hi), color=(90, 110, 90), object="transformer")
    b.add(_cylinder(0.25, (0.0, 19.5, 3.5), (0.0, 19.5, 5.0)), color=(200, 200, 200), object="transformer")
    lo, hi = BOXES["battery container"]
    b.add(_box(lo, hi), color=(230, 230, 235), object="battery container")
    hub = np.array([-60.0, 45.0, 60.0])
    b.add(_cylinder(2.0, (-60.0, 45.0, 0.0), (-60.0, 45.0, 58.0)), color=(235, 235, 235), object="wind turbine")
    lo, hi = BOXES["nacelle"]
    b.add(_box(lo, hi), color=(225, 225, 225), object="nacelle")
    b.add(_turbine_blades(hub), color=(240, 240, 240), object="wind turbine")
    b.add(_mast(), color=(200, 60, 40), object="met mast")
    b.annotate("control building", aliases=("control room", "office"), front=(0.0, -1.0, 0.0))
    b.annotate("solar array", aliases=("solar panels", "panels"))
    b.annotate("transformer")
    b.annotate("battery container", aliases=("battery", "batteries"))
    b.annotate("wind turbine", aliases=("turbine",))
    b.annotate("nacelle", front=(1.0, 0.0, 0.0))
    b.annotate("met mast", aliases=("mast",))
    return b.build(requests=REQUESTS, flight_bounds=np.array([[-105.0, -75.0, 1.0], [85.0, 75.0, 95.0]]),
                   home=(0.0, -60.0, 1.5), description="an energy site the project never saw (tests/energy_site.py)")


def write_energy_site(folder: Path) -> Path:
    """Write the site as GLB + sidecar under ``folder``; the path to load."""
    return save_scene(build_energy_site(), Path(folder) / "energy_site.glb")

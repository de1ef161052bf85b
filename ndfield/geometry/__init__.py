"""Geometry shared by every stage: directions, fisheye lenses, solid angles, remapping.

Contents
--------
:mod:`ndfield.geometry.directions` — angles, vectors and pixel grids
    :func:`direction_from_angles` ``(azimuth_deg, elevation_deg) -> (..., 3)`` and its
    inverse :func:`angles_from_direction`; :func:`camera_basis`;
    :func:`equirect_directions` ``(width) -> (H, W, 3)``, :func:`equirect_directions_at`,
    :func:`equirect_pixels_from_directions`, :func:`equirect_pixel_index`;
    :func:`fisheye_directions` ``(size_px, lens) -> (dirs (H, W, 3), valid)``,
    :func:`fisheye_directions_at`, :func:`fisheye_off_axis_deg`,
    :func:`fisheye_pixels_from_directions`
:mod:`ndfield.geometry.fisheye` — lenses and their projections
    :class:`FisheyeLens` ``(projection, fov_deg, centre_px, radius_px)``, the lens
    geometry every fisheye function takes, and :data:`DEFAULT_LENS`;
    :data:`PROJECTIONS`, :data:`Projection`, :func:`radius_from_angle_px`,
    :func:`angle_from_radius_deg`, :func:`radiance_view`
:mod:`ndfield.geometry.solid_angles` — solid angles [sr]
    :func:`equirect_solid_angles`, :func:`equirect_density`, :func:`fisheye_solid_angles`,
    :func:`fisheye_projected_solid_angles` (cos-weighted), :func:`disc_solid_angle_sr`
    (the sun's disc)
:mod:`ndfield.geometry.image_circle` — finding a fisheye's image circle
    :func:`detect_image_circle`
:mod:`ndfield.geometry.remap` — float32, flux-conserving remapping with a validity mask
    :func:`panorama_to_fisheye` ``(pano, yaw_deg, pitch_deg, size_px, ...) -> (img, valid)``,
    :func:`fisheye_to_panorama` ``(img, width, lens, yaw_deg=, pitch_deg=) -> (pano, valid)``,
    :func:`panorama_resize`, :func:`resample_conserving_flux` (the engine behind them,
    with :class:`SourceGrid`, :class:`DestinationGrid` and :class:`Sampling`),
    :data:`MAX_SIDE_PX`

Everything listed is importable from :mod:`ndfield.geometry` itself.

World frame
-----------
Directions are unit vectors in a local east-north-up frame: ``x`` = east, ``y`` = north,
``z`` = up.  Azimuth is measured in degrees east of true north (as in :mod:`ndfield.units`)
and elevation in degrees above the horizon, so ``d = (sin az cos el, cos az cos el, sin el)``.

Camera frame and view angles
----------------------------
A camera looks along ``forward``; ``yaw_deg`` is the azimuth of the view direction
[deg east of north], ``pitch_deg`` its elevation [deg] (+90 looks at the zenith) and
``roll_deg`` a rotation of the camera about its view axis, positive clockwise as seen from
behind the camera (the image content then turns counter-clockwise).  With roll 0 the
camera's ``right`` vector is horizontal and ``up`` lies in the vertical plane through the
view direction; the camera is tilted, not turned, to reach a pitch, so for pitch = +90 the
image top points to azimuth ``yaw + 180`` and the image right to azimuth ``yaw + 90``.

Image coordinates
-----------------
Row 0 is the top of the picture (the camera's ``up``), column 0 is the left as seen looking
through the camera (Radiance's ``-Y H +X W`` order).  Continuous pixel coordinates
``(x, y)`` run over ``[0, W] × [0, H]``; pixel ``[i, j]`` covers ``[j, j+1] × [i, i+1]``
and its centre is ``(j + 0.5, i + 0.5)``.  A fisheye's image circle has centre
``centre_px = (cx, cy)`` in these coordinates (default ``(W/2, H/2)``, Radiance's) and
radius ``radius_px`` (default ``min(W, H)/2``), which corresponds to the off-axis angle
``fov_deg / 2``.  A point at distance ``rho`` and polar angle ``phi`` (counter-clockwise
from the image right) sits at ``x = cx + rho cos phi``, ``y = cy - rho sin phi`` and looks
along ``sin t cos phi · right + sin t sin phi · up + cos t · forward``, with ``t`` the
off-axis angle given by the projection (:mod:`ndfield.geometry.fisheye`).

Panoramas follow :mod:`ndfield.units`: width = 2 × height, column centre ``u`` at azimuth
``(u + 0.5)/W × 360°``, row centre ``v`` at elevation ``90° − (v + 0.5)/H × 180°``.
"""

from ndfield.geometry.directions import (
    angles_from_direction,
    camera_basis,
    direction_from_angles,
    equirect_directions,
    equirect_directions_at,
    equirect_pixel_index,
    equirect_pixels_from_directions,
    fisheye_directions,
    fisheye_directions_at,
    fisheye_off_axis_deg,
    fisheye_pixels_from_directions,
)
from ndfield.geometry.fisheye import (
    DEFAULT_LENS,
    PROJECTIONS,
    FisheyeLens,
    Projection,
    angle_from_radius_deg,
    radiance_view,
    radius_from_angle_px,
)
from ndfield.geometry.image_circle import detect_image_circle
from ndfield.geometry.remap import (
    MAX_SIDE_PX,
    DestinationGrid,
    Sampling,
    SourceGrid,
    fisheye_to_panorama,
    panorama_resize,
    panorama_to_fisheye,
    resample_conserving_flux,
)
from ndfield.geometry.solid_angles import (
    disc_solid_angle_sr,
    equirect_density,
    equirect_solid_angles,
    fisheye_projected_solid_angles,
    fisheye_solid_angles,
)

__all__ = [
    "FisheyeLens",
    "DEFAULT_LENS",
    "PROJECTIONS",
    "Projection",
    "radius_from_angle_px",
    "angle_from_radius_deg",
    "radiance_view",
    "direction_from_angles",
    "angles_from_direction",
    "camera_basis",
    "equirect_directions",
    "equirect_directions_at",
    "equirect_pixels_from_directions",
    "equirect_pixel_index",
    "fisheye_directions",
    "fisheye_directions_at",
    "fisheye_off_axis_deg",
    "fisheye_pixels_from_directions",
    "equirect_solid_angles",
    "equirect_density",
    "fisheye_solid_angles",
    "fisheye_projected_solid_angles",
    "disc_solid_angle_sr",
    "detect_image_circle",
    "resample_conserving_flux",
    "SourceGrid",
    "DestinationGrid",
    "Sampling",
    "panorama_to_fisheye",
    "fisheye_to_panorama",
    "panorama_resize",
    "MAX_SIDE_PX",
]

"""The scene's ground grid: lines on the ground plane covering the flight area."""

from __future__ import annotations

import numpy as np
import pytest

from groundstation.panels.scene import ground_grid_segments


def test_ground_grid_is_lines_on_the_ground_plane() -> None:
    segs = ground_grid_segments(half_width_m=3.0, cell_m=1.0)
    assert segs.shape == (14, 2, 3)  # 7 lines north-south, 7 east-west
    assert np.all(segs[..., 2] == 0.0)  # NED: z = 0 is the ground
    assert segs.min() == -3.0 and segs.max() == 3.0
    lengths = np.linalg.norm(segs[:, 1] - segs[:, 0], axis=1)
    np.testing.assert_allclose(lengths, 6.0)
    # every line is parallel to an axis, at one of the cell ticks
    along_east = segs[:7]
    np.testing.assert_allclose(along_east[:, 0, 0], np.arange(-3.0, 3.5, 1.0))
    np.testing.assert_allclose(along_east[:, 0, 0], along_east[:, 1, 0])


def test_fallback_airframe_is_the_vehicle_file() -> None:
    from groundstation.panels.scene import Airframe, load_airframe

    fallback, loaded = Airframe(), load_airframe()
    for name in ("span_m", "chord_m", "gap_m", "rotor_radius_m", "ground_z_ned_m"):
        assert getattr(fallback, name) == pytest.approx(getattr(loaded, name)), name
    np.testing.assert_allclose(fallback.rotor_positions_frd_m, loaded.rotor_positions_frd_m)

"""The CraGL "articulated in these poses" label builder (tests/realdata/_cragl_labels.py) on
hand-made bone transforms."""

from __future__ import annotations

import numpy as np
import pytest

from tests.realdata._cragl_labels import (
    articulated_label,
    polar_rotation,
    read_tmat,
    relative_turn_deg,
)


def rot_z(deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def transforms(blocks: list[np.ndarray]) -> np.ndarray:
    """(B, 4, 3) row-vector transforms with the given 3x3 blocks and some translation."""
    return np.stack([np.vstack([b, [0.3 * i, -0.1, 0.2]]) for i, b in enumerate(blocks)])


def test_polar_rotation_strips_scale_and_shear():
    r = rot_z(37.0)
    stretch = np.diag([1.2, 0.9, 1.05])  # symmetric positive factor: R·S is its polar form
    got = polar_rotation((r @ stretch)[None])[0]
    np.testing.assert_allclose(got, r, atol=1e-12)
    reflected = polar_rotation(np.diag([1.0, 1.0, -2.0])[None])[0]
    assert np.linalg.det(reflected) == pytest.approx(1.0)


def test_relative_turn_is_the_largest_over_the_poses_and_ignores_scale():
    still = transforms([np.eye(3), np.eye(3), np.eye(3)])
    bent = transforms([np.eye(3), 1.1 * rot_z(25.0), rot_z(25.0) @ np.diag([1.0, 1.3, 1.0])])
    turn = relative_turn_deg([still, bent])
    assert turn[0, 1] == pytest.approx(25.0, abs=1e-6)
    assert turn[1, 2] == pytest.approx(0.0, abs=1e-5)  # same rotation, different stretch
    np.testing.assert_allclose(turn, turn.T, atol=1e-9)


def test_label_needs_a_blend_and_two_weighted_bones_turning_apart():
    # bones 0 and 1 turn apart by 15° in pose 2; bone 2 turns with bone 1 (relative 0°)
    poses = [
        transforms([np.eye(3), rot_z(5.0), rot_z(5.0)]),
        transforms([np.eye(3), rot_z(15.0), rot_z(15.0)]),
    ]
    w = np.array(
        [
            [0.5, 0.5, 0.0],  # blend of turning bones: articulated
            [0.0, 0.5, 0.5],  # blend of bones that move together: not
            [0.95, 0.05, 0.0],  # dominated by one bone: not
            [0.85, 0.05, 0.10],  # blend, bone 1 under 0.1, bones 0 and 2 turn: articulated
            [0.85, 0.15, 0.0],  # blend, bones 0 and 1 turn: articulated
        ]
    )
    np.testing.assert_array_equal(articulated_label(w, poses), [True, False, False, True, True])
    gentle = [transforms([np.eye(3), rot_z(9.0), rot_z(9.0)])]  # under 10°: nothing turns
    assert not articulated_label(w, gentle).any()
    with pytest.raises(ValueError, match="number of bones"):
        articulated_label(w[:, :2], poses)


def test_read_tmat_round_trip(tmp_path):
    t = transforms([rot_z(10.0), np.eye(3)])
    path = tmp_path / "x-1.Tmat"
    path.write_text("\n".join(" ".join(f"{x:.17g}" for x in row) for row in t.reshape(-1, 3)))
    np.testing.assert_array_equal(read_tmat(path), t)
    path.write_text("1 2 3")
    with pytest.raises(ValueError, match="multiple of 12"):
        read_tmat(path)

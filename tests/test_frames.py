"""Tooth frame (Eq (4-1)–(4-5)) and circle fit (App B) against known geometry."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy.spatial.transform import Rotation

from conftest import SMALL, small_demo
from toothpbd.analysis.frames import (
    fit_circle,
    rocking_angles,
    sensor_to_tooth,
    to_tooth_frame,
    tooth_row_direction,
    transport_torque,
)
from toothpbd.data.alignment import align_streams
from toothpbd.world.kinematic import angle_profile


def test_tooth_row_along_the_sensor_y_axis():
    """Eq (4-1)'s y = a x + b cannot fit this; the total-least-squares line can."""
    teeth = np.array([[0.02, -0.011, 0.06], [0.0201, 0.0, 0.06], [0.0199, 0.011, 0.06]])
    u = tooth_row_direction(teeth)
    np.testing.assert_allclose(u, [0.0, 1.0, 0.0], atol=0.02)
    A = np.column_stack([teeth[:, 0], np.ones(3)])
    a, _ = np.linalg.lstsq(A, teeth[:, 1], rcond=None)[0]
    assert abs(a) > 20  # the regression slope blows up


@pytest.mark.parametrize("angle", [-3.0, -1.2, 0.0, 0.7, 1.5707963, 2.9])
def test_tooth_row_direction_any_angle(angle):
    u = np.array([np.cos(angle), np.sin(angle), 0.0])
    teeth = np.array([0.01, 0.02, 0.06]) + np.outer([-0.01, 0.0, 0.01], u)
    np.testing.assert_allclose(tooth_row_direction(teeth), u, atol=1e-12)


def test_circle_fit_exact_on_a_circle():
    phi = np.linspace(0.3, 1.4, 50)
    centre, radius = fit_circle(0.01 + 0.08 * np.cos(phi), -0.015 + 0.08 * np.sin(phi))
    np.testing.assert_allclose(centre, [0.01, -0.015], atol=1e-12)
    assert radius == pytest.approx(0.08, abs=1e-12)


def test_kinematic_recording_comes_back_to_its_truth():
    """Angle, rotation centre and spring torque of the known-geometry fixture."""
    demo = small_demo(seed=4, force_noise_N=0.0, torque_noise_Nm=0.0, timestamp_jitter_s=0.0)
    samples, _ = align_streams(demo.pose, demo.wrench, demo.setup.clock_offset_s, 0.05)
    tf = to_tooth_frame(samples, demo.setup)
    # the tooth frame of the generator: x along the row, origin at the target tooth
    H = sensor_to_tooth(demo.setup)
    row = demo.truth["tooth_row_angle_rad"]
    # the generator wobbles the neighbours by 0.5 mm on 10 mm: a few degrees of row error
    np.testing.assert_allclose(H[0, :3], [np.cos(row), np.sin(row), 0.0], atol=0.05)
    centre, radius = fit_circle(tf.position[:, 1], tf.position[:, 2])
    np.testing.assert_allclose(centre, demo.truth["rotation_centre_tooth_m"][1:], atol=1e-3)
    assert radius == pytest.approx(demo.truth["handle_radius_m"], abs=1e-3)
    t = samples["t_s"].to_numpy() - demo.truth["t_start_s"]
    theta, _ = angle_profile(t, SMALL)
    ox = rocking_angles(tf.rotation, tf.rotation[0])[:, 0]
    np.testing.assert_allclose(ox, theta - theta[0], atol=2e-3)
    tq = transport_torque(tf.torque, tf.force, np.array([0.0, *centre]))
    k = np.polyfit(theta, tq[:, 0], 1)[0]
    assert k == pytest.approx(demo.truth["stiffness_Nm_per_rad"], rel=0.03)


def test_orientation_transform_is_a_rotation_product():
    """R_t = R_s2t R_r2s R_r: the rotation angle about x of a handle rotating about x."""
    from toothpbd.data.recording import Setup

    rng = np.random.default_rng(0)
    H = np.eye(4)
    H[:3, :3] = Rotation.random(random_state=1).as_matrix()
    teeth = np.array([[0.0, -0.01, 0.06], [0.0, 0.0, 0.06], [0.0, 0.01, 0.06]])
    setup = Setup("d", "pig", "molar", teeth, H, {"pose": 100.0, "wrench": 100.0},
                  {"force_N": 660.0, "torque_Nm": 60.0})
    M = sensor_to_tooth(setup)[:3, :3] @ H[:3, :3]
    theta = rng.uniform(-0.5, 0.5, 20)
    C = Rotation.random(random_state=2)
    R_r = Rotation.from_matrix(M.T) * Rotation.from_euler("x", theta[:, None]) * C
    abc = R_r.as_euler("ZYX")
    df = pd.DataFrame({"x_m": 0.0, "y_m": 0.0, "z_m": 0.0, "a_rad": abc[:, 0],
                       "b_rad": abc[:, 1], "c_rad": abc[:, 2], "fx_N": 0.0, "fy_N": 0.0,
                       "fz_N": 0.0, "tx_Nm": 0.0, "ty_Nm": 0.0, "tz_Nm": 0.0})
    tf = to_tooth_frame(df, setup)
    ox = rocking_angles(tf.rotation, tf.rotation[0])
    np.testing.assert_allclose(ox[:, 0], theta - theta[0], atol=1e-9)
    np.testing.assert_allclose(ox[:, 1:], 0.0, atol=1e-9)

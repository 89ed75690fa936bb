"""The elastic-perfectly plastic moment-angle law of a joint (eqs. 8-12) and fracture (eq. 14),
driven through the solver's own ti.func (taichi_dem.plasticity.return_map)."""
import numpy as np
import pytest

from taichi_dem.plasticity import moment_angle_path

K, M0 = 2.0e3, 1.5   # joint stiffness [N m/rad], first-yield moment [N m]
TH0 = M0 / K


def backbone(theta):
    theta = np.abs(theta)
    return np.where(theta <= TH0, K * theta, 1.5 * M0 * (1 - (TH0 / np.maximum(theta, TH0)) ** 2 / 3))


def path(*knots, n=2000):
    pts = [np.linspace(a, b, n, endpoint=False) for a, b in zip(knots[:-1], knots[1:])]
    return np.concatenate(pts + [np.array([knots[-1]])]) * TH0


def test_elastic_below_first_yield_moment():
    th = path(0, 0.999, -0.999, 0.5)
    r = moment_angle_path(th, k=K, m0=M0)
    assert np.allclose(r["moment"], K * th, rtol=0, atol=1e-15 * M0)
    assert np.all(r["plastic_angle"] == 0) and np.all(r["plastic_work"] == 0)


def test_monotonic_loading_follows_eq12_and_tends_to_fully_plastic():
    th = path(0, 200)
    r = moment_angle_path(th, k=K, m0=M0)
    assert np.allclose(r["moment"], backbone(th), rtol=1e-12, atol=1e-14)
    assert r["moment"][-1] / M0 == pytest.approx(1.5 * (1 - 1 / (3 * 200**2)), rel=1e-12)
    assert 1.4999 < r["moment"][-1] / M0 < 1.5


def test_unloading_slope_equals_elastic_stiffness():
    th = path(0, 5, 3)
    r = moment_angle_path(th, k=K, m0=M0)
    unload = th < th.max() - 1e-12
    unload[: np.argmax(th)] = False
    slope = np.diff(r["moment"][unload]) / np.diff(th[unload])
    assert np.allclose(slope, K, rtol=1e-9)
    assert np.all(np.diff(r["plastic_angle"][unload]) == 0)


def test_reloading_rejoins_the_backbone_where_unloading_left_it():
    th = path(0, 5, 3, 5, 8)   # unloading by 2 theta_0 stays inside the elastic range 2 M_bb/k
    r = moment_angle_path(th, k=K, m0=M0)
    i_top = np.argmax(th[: len(th) // 2])
    m_top = r["moment"][i_top]
    reload = np.arange(len(th)) > len(th) // 2
    seg = reload & (th <= th[i_top])
    # elastic all the way back to the turning point, no plastic flow on the way
    assert np.ptp(r["plastic_angle"][seg]) == 0
    back = np.argmin(np.abs(np.where(reload, th, np.inf) - th[i_top]))
    assert r["moment"][back] == pytest.approx(m_top, rel=1e-9)
    beyond = reload & (th > th[i_top] * (1 + 1e-9))
    assert np.allclose(r["moment"][beyond], backbone(th[beyond]), rtol=1e-9)


def test_reversed_loading_yields_at_the_grown_moment_in_the_other_sense():
    th = path(0, 5, -20)
    r = moment_angle_path(th, k=K, m0=M0)
    m_top = backbone(5 * TH0)
    assert r["moment"].min() >= -1.5 * M0
    # yield in reverse starts when M = -M_bb(theta_B) (isotropic hardening)
    rev = np.arange(len(th)) > np.argmax(th)
    first_flow = np.argmax(rev & (np.abs(np.diff(r["plastic_angle"], prepend=0)) > 0))
    assert r["moment"][first_flow] == pytest.approx(-m_top, rel=1e-3)


def test_plastic_work_equals_the_area_enclosed_by_the_moment_angle_path():
    th = path(0, 4, -6, 3, -2, 1, n=20000)
    r = moment_angle_path(th, k=K, m0=M0)
    m = r["moment"]
    area = np.sum(0.5 * (m[1:] + m[:-1]) * np.diff(th))     # int M dtheta
    stored = 0.5 * m[-1] ** 2 / K                              # elastic energy left in the joint
    assert r["plastic_work"][-1] > 0
    assert r["plastic_work"][-1] == pytest.approx(area - stored, rel=1e-6)
    assert np.all(np.diff(r["plastic_work"]) >= 0)


def test_joint_breaks_at_the_fracture_angle_and_carries_no_moment_after():
    th_d = 10 * TH0
    keep = moment_angle_path(path(0, 9.99, 0), k=K, m0=M0, theta_d=th_d)
    assert np.all(keep["intact"] == 1)
    th = path(0, 10.0001, 3, 12, -5)
    r = moment_angle_path(th, k=K, m0=M0, theta_d=th_d)
    broken = np.argmax(r["intact"] == 0)
    assert th[broken] >= th_d and th[broken - 1] < th_d
    assert np.all(r["moment"][broken:] == 0) and np.all(r["intact"][broken:] == 0)

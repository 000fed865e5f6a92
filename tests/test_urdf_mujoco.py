"""URDF arms through Pinocchio, and MuJoCo as an independent plant."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import blfcontrol as bc
from blfcontrol.models.mujoco_plant import MujocoPlant
from blfcontrol.models.urdf import BUNDLED_ARMS, PinocchioArm, bundled_arm, two_link_urdf
from blfcontrol.integrators import rk4_hold


@pytest.fixture(scope="module", params=["ur5", "panda"])
def arm(request: pytest.FixtureRequest) -> PinocchioArm:
    return bundled_arm(request.param)


def states(arm: PinocchioArm, count: int = 30, seed: int = 3):  # noqa: ANN201
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield rng.uniform(-np.pi, np.pi, arm.n), rng.uniform(-2, 2, arm.n), rng.uniform(-3, 3, arm.n), rng.normal(size=arm.n)


def test_bundled_arms(arm: PinocchioArm) -> None:
    assert arm.n == {"ur5": 6, "panda": 7}[arm.name]
    np.testing.assert_array_equal(arm.effort_limit, BUNDLED_ARMS[arm.name]["torque_limit"])
    assert "panda_finger_joint1" not in arm.joint_names
    assert arm.p < 11 * arm.n  # the reduction removed unidentifiable columns


def test_properties_1_2_3(arm: PinocchioArm) -> None:
    h = 1e-6
    for q, dq, a, xi in states(arm):
        M = arm.mass_matrix(q)
        np.testing.assert_allclose(M, M.T, atol=1e-14)
        assert np.linalg.eigvalsh(M).min() > 0
        dM = (arm.mass_matrix(q + h * dq) - arm.mass_matrix(q - h * dq)) / (2 * h)
        S = dM - 2 * arm.coriolis(q, dq)
        # central difference error ~ h^2 |M'''| |dq|^3 ~ 1e-10
        np.testing.assert_allclose(S + S.T, 0.0, atol=1e-7)
        assert abs(xi @ S @ xi) < 1e-7 * (xi @ xi)
        # Property 3 holds for the Christoffel form of V_m: V_m(q, a) b = V_m(q, b) a
        np.testing.assert_allclose(arm.coriolis(q, dq) @ a, arm.coriolis(q, a) @ dq, atol=1e-11)


def test_property5_base_regressor_equals_inverse_dynamics(arm: PinocchioArm) -> None:
    """Y_b(q, dq, ddq) theta_b = rnea(q, dq, ddq) + F_d dq to 1e-9 (rounding: ~1e-13)."""
    for q, dq, a, _ in states(arm):
        tau = arm.inverse_dynamics(q, dq, a)
        np.testing.assert_allclose(arm.regressor(q, dq, a) @ arm.theta, tau, atol=1e-9)
        np.testing.assert_allclose(arm.regressor_physical(q, dq, a) @ arm.theta_physical, tau, atol=1e-9)
        # and with the model's own terms: M ddq + V_m dq + G + F_d dq
        lhs = arm.mass_matrix(q) @ a + arm.coriolis(q, dq) @ dq + arm.gravity(q) + arm.friction(dq)
        np.testing.assert_allclose(lhs, tau, atol=1e-9)
    assert np.linalg.matrix_rank(arm.base_map) == arm.p
    np.testing.assert_allclose(arm.base_map @ arm.theta_physical, arm.theta, rtol=1e-15)


def test_base_reduction_is_minimal(arm: PinocchioArm) -> None:
    """The kept columns are independent over random states (full column rank)."""
    W = np.vstack([arm.regressor(q, dq, a) for q, dq, a, _ in states(arm, 60, seed=9)])
    s = np.linalg.svd(W / np.linalg.norm(W, axis=0), compute_uv=False)
    assert s[-1] > 1e-8 * s[0]


def test_two_link_urdf_equals_the_closed_form_model() -> None:
    pin_arm = PinocchioArm(two_link_urdf())
    closed = bc.TwoLinkArm()
    rng = np.random.default_rng(5)
    for _ in range(50):
        q, dq, a = rng.uniform(-3, 3, (3, 2))
        np.testing.assert_allclose(pin_arm.mass_matrix(q), closed.mass_matrix(q), atol=1e-12)
        np.testing.assert_allclose(pin_arm.coriolis(q, dq), closed.coriolis(q, dq), atol=1e-12)
        np.testing.assert_allclose(pin_arm.gravity(q), 0.0, atol=1e-12)
        np.testing.assert_allclose(pin_arm.friction(dq), closed.friction(dq), atol=1e-14)
        np.testing.assert_allclose(pin_arm.forward_dynamics(q, dq, a), closed.forward_dynamics(q, dq, a), atol=1e-10)


@pytest.mark.parametrize("name", ["ur5", "panda", "two_link"])
def test_mujoco_is_the_same_robot(name: str) -> None:
    """MuJoCo's mass matrix and bias forces equal Pinocchio's (to 1e-8), damping as passive force."""
    arm = PinocchioArm(two_link_urdf()) if name == "two_link" else bundled_arm(name)
    plant = MujocoPlant(arm, torque_limit=arm.effort_limit)
    for q, dq, _, _ in states(arm, 20):
        np.testing.assert_allclose(plant.mass_matrix(q), arm.mass_matrix(q), atol=1e-8)
        np.testing.assert_allclose(plant.bias(q, dq), arm.coriolis(q, dq) @ dq + arm.gravity(q), atol=1e-8)
        np.testing.assert_allclose(plant.passive(q, dq), -arm.friction(dq), atol=1e-12)


@pytest.mark.parametrize("name", ["ur5", "panda", "two_link"])
def test_the_generated_model_can_be_looked_at_and_touches_nothing(name: str) -> None:
    """The generated MJCF has visual geoms (a segment per link, for mujoco.viewer) that make no
    contact and add no mass: every body's mass and inertia are the URDF's, and the plant is
    stepped contact-free as before (the mass matrix test above is on this same model)."""
    arm = PinocchioArm(two_link_urdf()) if name == "two_link" else bundled_arm(name)
    plant = MujocoPlant(arm, torque_limit=arm.effort_limit)
    m = plant.model
    assert m.ngeom >= arm.n and plant.contact_free
    assert not np.any(m.geom_contype) and not np.any(m.geom_conaffinity)
    body_of_joint = m.jnt_bodyid[:arm.n]
    masses = [float(arm.model.inertias[i].mass) for i in range(1, arm.model.njoints)]
    np.testing.assert_array_equal(m.body_mass[body_of_joint], masses)


def test_mujoco_warnings_go_to_the_plant_not_to_a_log_file_in_the_working_folder(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A diverging MuJoCo plant warns (``Nan, Inf or huge value``): the text lands in the plant's
    description (and so the run's summary), not in ``MUJOCO_LOG.TXT`` of the working folder, on
    the Python step and on the compiled loop's C step alike."""
    from blfcontrol.models.mujoco_plant import c_step

    monkeypatch.chdir(tmp_path)
    plant = MujocoPlant(PinocchioArm(two_link_urdf()))
    for step in ("python", "c"):
        plant.reset([0.0, 0.0], [0.0, 0.0])
        assert plant.warning_messages() == []  # a reset starts the plant's record anew
        plant.data.qvel[:] = 1e200  # past MuJoCo's huge-value check: it warns and resets
        if step == "python":
            plant.step([0.0, 0.0], plant.timestep)
        elif c_step() is not None:
            c_step()(plant.model._address, plant.data._address)
        else:  # pragma: no cover - a MuJoCo wheel without its C library's address
            continue
        messages = plant.describe()["warning_messages"]
        assert len(messages) == 1 and "huge value" in messages[0], (step, messages)
        assert plant.warnings() and not (tmp_path / "MUJOCO_LOG.TXT").exists()


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_open_loop_torque_run_agrees_between_plants(name: str) -> None:
    """The same held torque sequence (gravity compensation plus a chirp) for 1 s on both plants.
    Both integrate with RK4 at 0.5 ms; the difference is their rounding and their algorithms'."""
    arm = bundled_arm(name)
    mj = MujocoPlant(arm, timestep=5e-4)
    q0 = np.full(arm.n, 0.1)
    q, dq = q0.copy(), np.zeros(arm.n)
    mj.reset(q, dq)
    for j in range(1000):
        t = j * 1e-3
        tau = arm.gravity(q) + 0.2 * np.sin(2 * np.pi * (1 + 2 * t) * t) * arm.effort_limit / 20
        q, dq = rk4_hold(arm.forward_dynamics, q, dq, tau, 5e-4, 2)
        mj.step(tau, 1e-3)
    moved = np.abs(q - q0).max()
    assert moved > 0.01  # the arm really moved
    # RK4 at 0.5 ms on both sides: their truncation errors are ~1e-10 here; 1e-8 leaves margin
    np.testing.assert_allclose(mj.q, q, atol=1e-8)
    np.testing.assert_allclose(mj.dq, dq, atol=1e-7)


def test_paper_two_link_on_mujoco_meets_the_claims() -> None:
    sc = bc.load_scenario("paper_sampled").replace(plant="mujoco")
    r = bc.simulate(sc)
    claims = bc.check_claims(bc.summarize(r))
    assert all(claims.values()), claims
    ref = bc.simulate(bc.load_scenario("paper_sampled").replace(duration=5.0))
    # same controller, same sampling: only the plants' integrators differ
    np.testing.assert_allclose(r.e[: ref.t.size], ref.e, atol=1e-9)


@pytest.mark.parametrize("name", ["ur5_mujoco", "panda_mujoco"])
def test_arm_scenarios_hold_their_bounds_short(name: str) -> None:
    """The shipped arm scenarios, first 3 s (the transient, where the bound is most at risk; the
    full 20 s runs are in the scenarios themselves)."""
    sc = bc.load_scenario(name).replace(duration=3.0)
    assert sc.plant == "mujoco" and sc.robot.gravity_on
    np.testing.assert_allclose(sc.controller.theta_hat0, 0.5 * sc.robot.theta)
    r = bc.simulate(sc)
    s = bc.summarize(r)
    assert s["constraint_held"], s["bound_ratio"]
    assert np.all(np.abs(r.tau) <= sc.torque_limit() + 1e-12)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: PinocchioArm("/no/such.urdf"), "does not exist"),
        (lambda: bundled_arm("kuka"), "unknown arm"),
        (lambda: PinocchioArm(two_link_urdf(), locked_joints=["elbow"]), "locked joint 'elbow'"),
        (lambda: PinocchioArm(two_link_urdf()).with_theta(np.ones(6)), "base parameters"),
    ],
)
def test_bad_urdf_input(make, match: str) -> None:  # noqa: ANN001
    with pytest.raises(bc.ConfigurationError, match=match):
        make()


def test_urdf_that_does_not_parse(tmp_path) -> None:  # noqa: ANN001
    f = tmp_path / "broken.urdf"
    f.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(bc.ConfigurationError, match="cannot parse URDF"):
        PinocchioArm(f)


def test_septic_waypoints_are_c3() -> None:
    tr = bc.SepticWaypoints([[0.0, 0.0], [1.0, -0.5], [0.5, 0.5]], [1.0, 3.0, 4.5])
    h = 1e-5
    t = np.linspace(0.0, 6.0, 601)
    t = t[np.min(np.abs(t[:, None] - np.array([1.0, 3.0, 4.5])[None, :]), axis=1) > 3 * h]
    a, up, dn = tr(t), tr(t + h), tr(t - h)
    for k in range(3):
        # central differences: error ~ h^2 |q^(k+2)| <= ~1e-6 for these polynomial pieces
        np.testing.assert_allclose(a[k + 1], (up[k] - dn[k]) / (2 * h), atol=1e-5)
    at = tr(3.0)
    np.testing.assert_allclose(at.q, [1.0, -0.5])
    for d in at[1:]:
        np.testing.assert_allclose(d, 0.0, atol=1e-12)
    np.testing.assert_allclose(tr(10.0).q, [0.5, 0.5])
    with pytest.raises(bc.ConfigurationError, match="strictly increasing"):
        bc.SepticWaypoints([[0.0], [1.0]], [1.0, 1.0])


def test_any_urdf_by_path_relative_to_the_scenario_file(tmp_path) -> None:  # noqa: ANN001
    """A scenario file naming a URDF by a path relative to itself, on both plants."""
    import shutil

    (tmp_path / "arms").mkdir()
    shutil.copy(two_link_urdf(), tmp_path / "arms" / "my_arm.urdf")
    text = (Path(bc.__file__).parent / "scenarios" / "paper_sampled.toml").read_text()
    text = text.replace('model = "two_link"\ntheta = [3.473, 0.196, 0.242, 5.3, 1.1]',
                        'model = "urdf"\nurdf = "arms/my_arm.urdf"')
    text = text.replace("Gamma = [50.0, 0.5, 1.0, 80.0, 2.5]", "Gamma_normalized = 10.0")
    text = text.replace("theta_hat = [0.0, 0.0, 0.0, 0.0, 0.0]", "theta_hat_factor = 0.0")
    text = text.replace("duration_s = 60.0", "duration_s = 2.0")
    (tmp_path / "s.toml").write_text(text)
    sc = bc.load_scenario(tmp_path / "s.toml")
    assert isinstance(sc.robot, PinocchioArm) and sc.robot.urdf_path.name == "my_arm.urdf"
    a = bc.simulate(sc)
    b = bc.simulate(sc.replace(plant="mujoco", substeps=2))
    assert a.meta["status"] == b.meta["status"] == "completed"
    np.testing.assert_allclose(a.q, b.q, atol=1e-8)  # the same robot on two independent plants
    assert bc.summarize(a)["constraint_held"]
    back = bc.scenario_file.scenario_from_dict(__import__("tomllib").loads(bc.dump_scenario(sc)))[0]
    assert back.robot.urdf_path.resolve() == (tmp_path / "arms" / "my_arm.urdf").resolve()

"""The SnakeModel block: ports, parameters, physical behaviour of the plant and its integrator."""

import numpy as np
import pytest

from cosim.errors import BlockError
from components.snake_model import SnakeModel
from components.usm import dynamics as Dyn
from components.usm.kinematics import link_poses
from components.usm.link_model import added_mass_matrix, rigid_body_matrix
from components.usm.params import UsmParams

H = 1e-3  # the closed loop's plant step (SPEC 5)


def run(block, duration, h=H, u=None, tau=None, controller=None):
    """Step ``block`` for ``duration`` [s] at communication step h; ``controller(outputs) -> tau``
    closes a joint loop sampled at h (zero-order hold). Returns the final outputs."""
    inputs = {
        "u": np.zeros(block.P.n_thrusters) if u is None else np.asarray(u, float),
        "tau": np.zeros(block.P.n_joints) if tau is None else np.asarray(tau, float),
    }
    for k in range(int(round(duration / h))):
        t = k * h
        if controller is not None:
            inputs["tau"] = controller(block.compute_outputs(t, inputs))
        block.do_step(t, h, inputs)
    return block.compute_outputs(duration, inputs)


def started(block):
    block.initialize(0.0)
    return block


def quaternion_about_x(angle):
    return [np.cos(angle / 2), np.sin(angle / 2), 0.0, 0.0]


def moving_start(**options):
    rng = np.random.default_rng(3)
    return started(
        SnakeModel(
            "usm",
            p0=[0.0, 10.0, -5.0],
            theta0=rng.uniform(-0.5, 0.5, 8),
            nu0=[0.4, 0.05, -0.05, 0.2, -0.1, 0.15],
            theta_dot0=rng.uniform(-0.5, 0.5, 8),
            **options,
        )
    )


# ----- the block contract ----------------------------------------------------------------
def test_ports_sizes_and_no_direct_feedthrough():
    block = SnakeModel("usm")
    assert {n: p.size for n, p in block.input_ports.items()} == {"u": 7, "tau": 8}
    sizes = {n: p.size for n, p in block.output_ports.items()}
    assert sizes == {"p": 3, "q": 4, "theta": 8, "nu": 6, "theta_dot": 8, "x": 29, "p_e": 3, "q_e": 4, "nu_e": 6}
    for name in block.output_ports:
        assert block.direct_dependencies(name) == ()
    assert block.parameter("integrator") == "rk4" and block.parameter("substeps") == 1


def test_outputs_are_the_state_and_the_end_effector():
    c = np.sqrt(0.5)
    block = started(SnakeModel("usm", p0=[0.0, 10.0, -5.0], q0=[c, 0, 0, c], nu0=[0.45, 0, 0, 0, 0, 0]))
    y = block.compute_outputs(0.0, {})
    np.testing.assert_allclose(y["p_e"], [0.0, 13.3, -5.0], atol=1e-12)  # SPEC 6.3 (a)
    np.testing.assert_allclose(y["q_e"], [c, 0, 0, c], atol=1e-15)
    np.testing.assert_allclose(y["nu_e"], [0.45, 0, 0, 0, 0, 0], atol=1e-15)
    np.testing.assert_array_equal(
        y["x"], np.concatenate([[0, 10, -5, c, 0, 0, c], np.zeros(8), [0.45, 0, 0, 0, 0, 0], np.zeros(8)])
    )
    np.testing.assert_array_equal(y["nu"], y["x"][15:21])


def test_chains_of_other_lengths_size_their_ports():
    block = started(SnakeModel("usm5", params=UsmParams.chain(5)))
    assert block.input_ports["tau"].size == 4 and block.output_ports["x"].size == 21
    y = run(block, 0.01, u=np.ones(7))
    assert np.isfinite(y["x"]).all()


# ----- parameters ------------------------------------------------------------------------
def test_model_parameters_from_toml_variant_and_overrides(tmp_path):
    path = tmp_path / "usm.toml"
    path.write_text("C_dC = 0.8\n")
    block = SnakeModel("usm", params_path=str(path), variant="heavy", rigid_inertia_scale=2.0)
    assert block.P.C_dC == 0.8 and block.P.link_masses[0] == pytest.approx(143.0)
    assert block.P.rigid_inertia_scale == 2.0
    block.set_parameter("damping", False)
    assert not block.P.damping
    assert SnakeModel("usm", hydrostatics=False).P.hydrostatics is False
    path.write_text('variant = "heavy"\n')
    assert SnakeModel("usm", params_path=str(path)).P.link_masses[0] == pytest.approx(143.0)
    assert SnakeModel("usm", params_path=str(path), variant="standard").P.link_masses[0] == pytest.approx(14.3)


def test_rigid_inertia_scale_scales_the_rigid_body_inertia_of_the_plant():
    """SPEC 7: M_i = s M_R,i + M_A,i. With s = 2 set on the block, its kernel matrices are exactly
    that, and at rest without drag and gravity the plant's acceleration solves M(theta) zeta_dot =
    B(theta) u with them. Catches the scale applied to M_A (or to the sum), a block that keeps its
    old model after set_parameter, and a derivative that does not use the scaled matrices."""
    theta0 = np.random.default_rng(4).uniform(-0.5, 0.5, 8)
    block = SnakeModel("usm", theta0=theta0, damping=False, hydrostatics=False)
    block.set_parameter("rigid_inertia_scale", 2.0)
    P = block.P
    expected = [
        2.0 * rigid_body_matrix(m, l, P.radius, P.cg_below_cb) + added_mass_matrix(l, P.radius, P.rho, P.C_a, P.alpha)
        for m, l in zip(P.link_masses, P.link_lengths)
    ]
    np.testing.assert_allclose(P.arrays.M_links, expected, rtol=1e-14, atol=1e-14)
    u = np.linspace(-5.0, 5.0, 7)
    block.initialize(0.0)
    zeta_dot = block.derivatives(0.0, block.x, {"u": u, "tau": np.zeros(8)})[P.state_layout.zeta]
    B_u = Dyn.actuation_matrix(P, theta0) @ u
    np.testing.assert_allclose(Dyn.mass_matrix(P, theta0) @ zeta_dot, B_u, rtol=1e-10, atol=1e-10)
    unscaled = Dyn.mass_matrix(UsmParams(damping=False, hydrostatics=False), theta0) @ zeta_dot
    assert np.abs(unscaled - B_u).max() > 1e-3


def test_bad_parameters_raise_naming_them(tmp_path):
    with pytest.raises(BlockError, match="params or params_path"):
        SnakeModel("usm", params=UsmParams(), params_path="x.toml")
    with pytest.raises(BlockError, match="params or params_path"):
        SnakeModel("usm", params=UsmParams(), variant="heavy")
    with pytest.raises(BlockError, match="variant"):
        SnakeModel("usm", variant="light")
    with pytest.raises(BlockError, match="nowhere.toml"):
        SnakeModel("usm", params_path=str(tmp_path / "nowhere.toml"))
    with pytest.raises(BlockError, match="rigid_inertia_scale"):
        SnakeModel("usm", rigid_inertia_scale=-1.0)
    with pytest.raises(BlockError, match="q0"):
        SnakeModel("usm", q0=[0, 0, 0, 0])
    with pytest.raises(BlockError, match="theta0"):
        SnakeModel("usm", theta0=np.zeros(7))
    path = tmp_path / "five.toml"
    path.write_text(
        "link_masses = [1.0, 1.0, 1.0, 1.0, 1.0]\nlink_lengths = [0.5, 0.1, 0.5, 0.1, 0.5]\n"
        "thruster_links = [3, 3, 5, 5, 5, 5, 5]\n"
    )
    block = SnakeModel("usm")
    with pytest.raises(BlockError, match="5 links"):
        block.set_parameter("params_path", str(path))


# ----- behaviour of the plant ------------------------------------------------------------
def test_straight_level_robot_at_rest_stays_at_rest():
    block = started(SnakeModel("usm", p0=[0.0, 10.0, -5.0]))
    x0 = block.x.copy()
    y = run(block, 10.0)
    np.testing.assert_array_equal(y["x"], x0)


def largest_link_tilt(block):
    """The largest angle [deg] between a link's z-axis and the vertical."""
    R_I, _ = link_poses(block.P, block.x[:3], block.x[3:7], block.x[7:15])
    return np.degrees(np.arccos(np.clip(R_I[:, 2, 2], -1.0, 1.0))).max()


@pytest.mark.slow
def test_rolled_robot_returns_upright():
    """CG below CB: the roll (weakly damped, SPEC 2.3) decays; the free z-joints may drift."""
    block = started(SnakeModel("usm", q0=quaternion_about_x(np.radians(30))))
    assert largest_link_tilt(block) == pytest.approx(30.0)
    tilts = []
    for _ in range(120):
        run(block, 0.5)
        tilts.append(largest_link_tilt(block))
    assert max(tilts[-20:]) < 1.5  # within 1.5 deg of upright over the last 10 s of 60 s
    assert max(tilts[-20:]) < 0.1 * max(tilts[:20])


@pytest.mark.slow
def test_longitudinal_thrust_equal_to_the_surge_drag_holds_half_a_metre_per_second():
    P = UsmParams()
    drag = Dyn.damping_vector(P, np.zeros(8), np.r_[0.5, np.zeros(13)])[0]
    assert drag == pytest.approx(6.5, abs=0.05)
    u = np.zeros(7)
    u[[2, 3]] = drag / 2  # the two e1 thrusters of link 5
    block = started(SnakeModel("usm"))
    y = run(block, 60.0, u=u)
    assert y["nu"][0] == pytest.approx(0.5, rel=0.01)
    assert abs(run(block, 1.0, u=u)["nu"][0] - y["nu"][0]) < 1e-5  # steady


@pytest.mark.slow
def test_quaternion_stays_unit_over_1000_seconds():
    block = started(SnakeModel("usm", nu0=[0.3, 0.0, 0.0, 1.0, 0.5, 0.2], theta_dot0=np.full(8, 0.3)))
    h = 0.01
    inputs = {"u": np.array([1.0, -1.0, 2.0, 1.0, 0.5, 0.5, -1.0]), "tau": np.full(8, 0.2)}
    worst = 0.0
    for k in range(100_000):
        block.do_step(k * h, h, inputs)
        if k % 100 == 0:
            worst = max(worst, abs(np.linalg.norm(block.x[3:7]) - 1.0))
    assert worst < 1e-14
    assert np.isfinite(block.x).all()
    assert abs(np.linalg.norm(block.compute_outputs(1000.0, inputs)["q_e"]) - 1.0) < 1e-14


def joint_pd(outputs):
    """The Table 6.1 joint PD (5.15) without compensation: the stiff loop of SPEC 5."""
    return -30.0 * (outputs["theta"] - 0.3) - 50.0 * outputs["theta_dot"]


@pytest.mark.slow
def test_rk4_converges_with_order_four_by_step_halving_in_open_loop():
    u = np.array([2.0, -1.0, 5.0, 4.0, 1.0, 1.0, -2.0])
    tau = np.linspace(-1.0, 1.0, 8)
    steps = [8e-3, 4e-3, 2e-3, 1e-3]
    finals = [run(moving_start(), 2.0, h=h, u=u, tau=tau)["x"] for h in steps]
    reference = run(moving_start(substeps=8), 2.0, h=1e-3, u=u, tau=tau)["x"]
    errors = np.array([np.abs(x - reference).max() for x in finals])
    orders = np.log2(errors[:-1] / errors[1:])
    assert np.all((orders > 3.6) & (orders < 4.4)), orders
    assert errors[-1] < 1e-8  # the 1 ms default is deep in the asymptotic range


@pytest.mark.slow
def test_rk4_at_1khz_converges_in_the_stiff_closed_joint_loop():
    """The joint PD (5.15) sampled at 1 kHz (SPEC 5): substeps halve the plant step inside each
    zero-order-hold interval; the default (one substep) is within 1e-9 of the converged answer."""
    u = np.array([2.0, -1.0, 5.0, 4.0, 1.0, 1.0, -2.0])
    finals = [run(moving_start(substeps=s), 1.0, u=u, controller=joint_pd)["x"] for s in (1, 2, 4)]
    reference = run(moving_start(substeps=16), 1.0, u=u, controller=joint_pd)["x"]
    errors = np.array([np.abs(x - reference).max() for x in finals])
    orders = np.log2(errors[:-1] / errors[1:])
    assert np.all((orders > 3.5) & (orders < 4.5)), orders
    assert errors[0] < 1e-9


def test_runs_are_deterministic_and_restartable_from_a_snapshot():
    u = np.array([2.0, -1.0, 5.0, 4.0, 1.0, 1.0, -2.0])
    a, b = moving_start(), moving_start()
    run(a, 0.2, u=u)
    run(b, 0.1, u=u)
    snapshot = b.get_state()
    run(b, 0.1, u=u)
    np.testing.assert_array_equal(a.x, b.x)
    c = moving_start()
    c.set_state(snapshot)
    run(c, 0.1, u=u)
    np.testing.assert_array_equal(c.x, b.x)


@pytest.mark.parametrize("substeps", [1, 3])
def test_compiled_rk4_step_equals_the_framework_rk4_bit_for_bit(substeps):
    from cosim.core.integrators import RK4

    rng = np.random.default_rng(7)
    block = SnakeModel(
        "plant",
        p0=(0.0, 10.0, -5.0),
        nu0=(0.45, 0.01, -0.02, 0.03, 0.05, 0.02),
        theta0=np.linspace(-0.3, 0.3, 8),
        theta_dot0=np.linspace(0.1, -0.2, 8),
    )
    block.initialize(0.0)
    u = {"u": rng.normal(size=7) * 5.0, "tau": rng.normal(size=8)}
    x = block.x.copy()
    compiled = block.rk4_step(0.0, x, 0.001, u, substeps)
    framework = RK4(substeps).step(lambda t, xi: block.derivatives(t, xi, u), 0.0, x.copy(), 0.001, block.project_state)
    assert np.array_equal(compiled, framework)
    assert np.array_equal(x, block.x)  # the input state is not modified


def test_the_compiled_rk4_is_used_only_when_rk4_is_chosen():
    assert SnakeModel("a")._compiled_rk4 is not None
    assert SnakeModel("b", integrator="scipy:RK45")._compiled_rk4 is None


def test_outputs_after_a_compiled_step_equal_the_outputs_of_the_state_and_stay_unwritten():
    """compute_outputs after a step hands out the buffer the step's kernel filled; the same state set
    through set_state (a new array) gives the outputs computed by plant_outputs_kernel alone."""
    u = {"u": np.array([2.0, -1.0, 5.0, 4.0, 1.0, 1.0, -2.0]), "tau": np.linspace(-1.0, 1.0, 8)}
    block = moving_start()
    block.do_step(0.0, 0.001, u)
    after_step = block.compute_outputs(0.001, u)
    kept = {name: value.copy() for name, value in after_step.items()}
    fresh = moving_start()
    fresh.set_state(block.get_state())
    recomputed = fresh.compute_outputs(0.001, u)
    for name in after_step:
        assert np.array_equal(after_step[name], recomputed[name]), name
    block.do_step(0.001, 0.001, u)
    block.compute_outputs(0.002, u)
    for name in after_step:  # the master passes outputs on without copying: they are never written again
        assert np.array_equal(after_step[name], kept[name]), name
    assert not np.array_equal(block.compute_outputs(0.002, u)["x"], kept["x"])


def test_a_pickled_plant_continues_bit_for_bit():
    """Its compiled calls and work arrays do not pickle: the copy makes its own."""
    import pickle

    thrust, torques = np.array([2.0, -1.0, 5.0, 4.0, 1.0, 1.0, -2.0]), np.linspace(-1.0, 1.0, 8)
    block = moving_start()
    run(block, 0.01, u=thrust, tau=torques)
    copy = pickle.loads(pickle.dumps(block))
    assert copy._compiled.work is not block._compiled.work and copy._compiled == block._compiled
    outputs = run(block, 0.01, u=thrust, tau=torques)
    outputs_of_copy = run(copy, 0.01, u=thrust, tau=torques)
    assert np.array_equal(copy.x, block.x)
    for name, value in outputs.items():
        assert np.array_equal(outputs_of_copy[name], value), name


def test_a_state_that_overflows_gives_nan_outputs_not_a_zero_division_error():
    """A diverging plant (--set k_theta_D=1e4 on the path-following loop) overflows its quaternion:
    the squares sum to Inf, q / |q| is 0, the next substep's |q| is 0. The compiled step divides
    as numpy does (NaN, not numba's ZeroDivisionError), so the master names the plant's output."""
    block = started(SnakeModel("plant"))
    x = block.x.copy()
    x[3:7] = 1e200  # |q|^2 overflows
    u = {"u": np.zeros(block.P.n_thrusters), "tau": np.zeros(block.P.n_joints)}
    x_next = block.rk4_step(0.0, x, 0.001, u, 2)
    assert np.isnan(x_next[3:7]).all()
    block.x = x_next
    assert np.isnan(block.compute_outputs(0.001, u)["q_e"]).all()
    x[3:7] = 0.0
    assert np.isnan(block.rk4_step(0.0, x, 0.001, u, 1)[3:7]).all()

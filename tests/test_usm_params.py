"""USM parameters: Appendix C defaults, the heavy variant, TOML loading, validation naming the field."""

import dataclasses

import numpy as np
import pytest

from components.usm.link_model import added_mass_matrix, rigid_body_matrix
from components.usm.params import FIELD_NAMES, UsmParams, UsmParamsError, load_params


def test_defaults_are_the_appendix_c_robot():
    P = UsmParams()
    assert (P.n_links, P.n_joints, P.n_thrusters, P.n_dof, P.n_state) == (9, 8, 7, 14, 29)
    assert P.link_masses == (14.3, 6.0, 12.7, 6.0, 9.8, 6.0, 12.7, 6.0, 7.8)
    assert sum(P.link_lengths) == pytest.approx(3.3)
    assert P.joint_axes == (2, 1, 2, 1, 2, 1, 2, 1)  # odd joints z, even joints y (SPEC 1)
    assert P.thruster_links == (3, 3, 5, 5, 5, 7, 7)
    assert P.rigid_inertia_scale == 1.0


def test_every_field_is_documented_with_unit_and_source():
    text = UsmParams.describe()
    for f in dataclasses.fields(UsmParams):
        assert f.metadata["unit"] and f.metadata["source"] and f.metadata["doc"], f.name
        assert text.count(f"{f.name} = ") == 1


def test_heavy_variant_has_ten_times_the_rigid_mass_and_the_true_added_mass():
    P, H = UsmParams(), UsmParams.heavy()
    assert np.allclose(H.link_masses, 10 * np.array(P.link_masses))
    for i, l in enumerate(P.link_lengths):
        M_A = added_mass_matrix(l, P.radius, P.rho, P.C_a, P.alpha)
        np.testing.assert_allclose(H.arrays.M_links[i] - M_A, 10 * (P.arrays.M_links[i] - M_A), rtol=1e-12)
        # still neutrally buoyant: no net force, ten times the restoring moments
        np.testing.assert_allclose(H.arrays.G_links[i][:3], 0.0, atol=1e-9)
        np.testing.assert_allclose(H.arrays.G_links[i][3:], 10 * P.arrays.G_links[i][3:], rtol=1e-12, atol=1e-9)


def test_rigid_inertia_scale_scales_only_the_rigid_body_part():
    M = {s: UsmParams(rigid_inertia_scale=s).arrays.M_links for s in (0.5, 1.0, 2.0)}
    np.testing.assert_allclose(M[2.0] - M[1.0], 2.0 * (M[1.0] - M[0.5]), atol=1e-12)
    P = UsmParams()
    for i, (m, l) in enumerate(zip(P.link_masses, P.link_lengths)):
        np.testing.assert_allclose(
            M[1.0][i] - M[0.5][i], 0.5 * rigid_body_matrix(m, l, P.radius, P.cg_below_cb), atol=1e-12
        )


def test_rigid_body_matrix_has_the_link_mass_and_centre_of_gravity():
    m, l, r, d = 12.7, 0.584, 0.085, 0.0425
    M_R = rigid_body_matrix(m, l, r, d)
    np.testing.assert_allclose(M_R, M_R.T, atol=1e-14)
    assert np.linalg.eigvalsh(M_R).min() > 0
    np.testing.assert_allclose(M_R[:3, :3], m * np.eye(3))
    # M_R[3:, :3] = m S(r_g): the first moment of mass
    S = M_R[3:, :3] / m
    r_g = np.array([S[2, 1], S[0, 2], S[1, 0]])
    np.testing.assert_allclose(r_g, [l / 2, 0.0, -d], atol=1e-14)
    # the inertia about the CG (parallel-axis theorem) is that of a real body: positive definite
    # and obeying the triangle inequality of principal moments
    I_cg = M_R[3:, 3:] - m * (r_g @ r_g * np.eye(3) - np.outer(r_g, r_g))
    principal = np.linalg.eigvalsh(I_cg)
    assert principal.min() > 0
    assert principal[0] + principal[1] >= principal[2] - 1e-12


def test_added_mass_matrix_is_positive_semidefinite_with_the_erratum_fixed():
    M_A = added_mass_matrix(0.726, 0.085, 1000.0, 1.0, 0.2)
    np.testing.assert_allclose(M_A, M_A.T)
    assert np.linalg.eigvalsh(M_A).min() > -1e-12
    assert M_A[4, 4] > 0  # SPEC 2.2: +l^2/3


def test_load_params_reads_toml_and_applies_overrides(tmp_path):
    path = tmp_path / "usm.toml"
    path.write_text('variant = "heavy"\nC_dC = 0.8\nrho = 1025.0\n')
    P = load_params(path, rho=1020.0)
    assert P.C_dC == 0.8 and P.rho == 1020.0
    assert P.link_masses[0] == pytest.approx(143.0)
    assert load_params(path, variant="standard").link_masses[0] == pytest.approx(14.3)  # the argument wins
    assert load_params() == UsmParams()
    assert load_params(rigid_inertia_scale=2.0).rigid_inertia_scale == 2.0


@pytest.mark.parametrize(
    "change, field",
    [
        ({"link_masses": (14.3, 6.0, -1.0, 6.0, 9.8, 6.0, 12.7, 6.0, 7.8)}, "link_masses"),
        ({"link_lengths": (0.62, 0.104, 0.0, 0.104, 0.726, 0.104, 0.584, 0.104, 0.37)}, "link_lengths"),
        ({"link_lengths": (0.62, 0.104)}, "link_lengths"),
        ({"link_masses": (1.0, 1.0), "link_lengths": (1.0, 1.0)}, "link_masses"),
        ({"thruster_links": (3, 3, 5, 5, 5, 7, 10)}, "thruster_links"),
        ({"thruster_directions": ((0, 0, 1),)}, "thruster_directions"),
        ({"thruster_positions": ((0, 0, 0),) * 7, "thruster_directions": ((0, 0, 2),) * 7}, "thruster_directions"),
        ({"radius": 0.0}, "radius"),
        ({"rho": -1.0}, "rho"),
        ({"C_dC": -0.5}, "C_dC"),
        ({"rigid_inertia_scale": float("nan")}, "rigid_inertia_scale"),
        ({"cg_below_cb": 0.2}, "cg_below_cb"),
        ({"gamma0": (0.0, 0.0, -2.0)}, "gamma0"),
        ({"quadrature_nodes": 1}, "quadrature_nodes"),
        ({"damping": "yes"}, "damping"),
    ],
)
def test_bad_values_are_rejected_naming_the_field(change, field):
    with pytest.raises(UsmParamsError, match=f"UsmParams.{field}"):
        UsmParams(**change)


def test_unknown_names_and_bad_files_are_named(tmp_path):
    with pytest.raises(UsmParamsError, match="masses"):
        load_params(masses=(1.0,))
    path = tmp_path / "bad.toml"
    path.write_text("C_dX = 1.0\n")
    with pytest.raises(UsmParamsError, match="C_dX.*bad.toml|bad.toml.*C_dX"):
        load_params(path)
    with pytest.raises(UsmParamsError, match="missing.toml"):
        load_params(tmp_path / "missing.toml")
    with pytest.raises(UsmParamsError, match="variant"):
        load_params(variant="light")
    assert "rigid_inertia_scale" in FIELD_NAMES


@pytest.mark.parametrize("n", [1, 3, 5, 9, 17, 33])
def test_chains_of_any_odd_length_are_valid(n):
    P = UsmParams.chain(n)
    assert P.n_links == n and P.n_thrusters == 7
    assert max(P.thruster_links) <= n
    assert P.arrays.M_links.shape == (n, 6, 6)
    if n == 9:
        assert P == UsmParams()


def test_even_chain_is_rejected():
    with pytest.raises(UsmParamsError, match="odd"):
        UsmParams.chain(8)


def test_volume_per_mass_makes_the_robot_buoyant_and_zero_inertia_scale_is_refused():
    from components.usm.dynamics import gravity_vector

    neutral = UsmParams()
    buoyant = UsmParams(volume_per_mass=1.1 / neutral.rho)  # 10 % more volume than mass
    q, theta = np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(neutral.n_joints)
    np.testing.assert_allclose(gravity_vector(neutral, q, theta)[:3], 0.0, atol=1e-12)
    # g sits on the left of (4.14b): a net upward force rho V g - m g shows as -0.1 m g along z
    total_mass = sum(neutral.link_masses)
    np.testing.assert_allclose(
        gravity_vector(buoyant, q, theta)[:3], [0.0, 0.0, -0.1 * total_mass * neutral.gravity], rtol=1e-12, atol=1e-9
    )
    with pytest.raises(UsmParamsError, match="rigid_inertia_scale"):
        UsmParams(rigid_inertia_scale=0.0)


def _imported_modules(path) -> list[str]:
    import ast

    names = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            names.append(node.module or "")
    return names


def test_the_model_library_does_not_import_the_framework():
    """components/usm/ is plain model code: no import of cosim (UsmParamsError is a ValueError)
    but of cosim.portable, the fixed-order numerics that give the same bits on every machine, a
    leaf that imports nothing of cosim itself."""
    from pathlib import Path

    root = Path(__file__).parents[1]
    for path in sorted((root / "components" / "usm").glob("*.py")):
        framework = [n for n in _imported_modules(path) if n.split(".")[0] == "cosim" and n != "cosim.portable"]
        assert not framework, f"{path.name} imports {framework}"
    assert not [n for n in _imported_modules(root / "cosim" / "portable.py") if n.split(".")[0] == "cosim"]
    assert issubclass(UsmParamsError, ValueError)


@pytest.mark.parametrize("n_links", [1, 3, 9])
def test_state_layout_tiles_the_plant_state_in_order(n_links):
    """p, q, theta, nu, theta_dot cover x = [p_1_I, q, theta, nu_1, theta_dot] once each, in that
    order, with the documented sizes; zeta = [nu; theta_dot]. Catches an off-by-one in any slice."""
    from components.usm.state import StateLayout

    P = UsmParams.chain(n_links) if n_links != 9 else UsmParams()
    layout = P.state_layout
    assert layout == StateLayout(n_links) and layout.size == P.n_state
    x = np.arange(P.n_state, dtype=float)
    parts = layout.split(x)
    assert [parts[k].size for k in StateLayout.PARTS] == [3, 4, n_links - 1, 6, n_links - 1]
    np.testing.assert_array_equal(np.concatenate([parts[k] for k in StateLayout.PARTS]), x)
    np.testing.assert_array_equal(x[layout.zeta], np.concatenate([parts["nu"], parts["theta_dot"]]))

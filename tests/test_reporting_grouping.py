"""components.reporting.grouping: which runs of a sweep share a comparison figure."""

import tomllib
from pathlib import Path

import pytest

from components.path_following.report import QUESTIONS, REFERENCES
from components.reporting.grouping import alone, family, group_runs, name_parts, natural_key

SCENARIOS = Path(__file__).resolve().parents[1] / "diagrams" / "scenarios"


def scenario_parameters(pattern="*"):
    """The parameters of the TOML scenarios matching ``pattern``, as summary.json holds them."""
    found = {}
    for path in sorted(SCENARIOS.glob(f"{pattern}.toml")):
        found[path.stem] = {k: v for k, v in tomllib.loads(path.read_text()).items() if k != "description"}
    return found


def by_stem(groups):
    return {g.stem: g for g in groups}


def test_the_chapter_6_scenarios_are_grouped_by_family_with_the_thesis_questions():
    runs = scenario_parameters("6.*")
    assert len(runs) == 22
    groups = by_stem(group_runs(runs, questions=QUESTIONS, references=REFERENCES))
    assert list(groups) == ["6.2", "6.3", "6.4", "6.5"]
    assert groups["6.2"].runs == tuple(
        f"6.2-{s}" for s in ("exp-0.1", "exp-0.3", "exp-0.5", "exp-0.7", "exp-1", "exp-1.5", "linear", "uniform")
    )
    assert groups["6.3"].runs == ("6.3a-exp-1.5", "6.3a-linear", "6.3a-uniform", "6.3b-opposite")  # a and b
    assert groups["6.4"].runs == tuple(f"6.4-mode-{m}" for m in (1, 2, 3, 4))
    assert groups["6.4"].labels == tuple(f"6.4-mode-{m} (joint_mode = {m})" for m in (1, 2, 3, 4))
    assert groups["6.2"].labels == groups["6.2"].runs  # shape and alpha differ: the names say it
    allocation = groups["6.5"]
    assert allocation.runs[0] == "6.2-uniform" and allocation.reference == ("6.2-uniform",)
    assert allocation.labels[0] == "6.2-uniform (reference)"
    assert sorted(allocation.runs[1:]) == sorted(n for n in runs if n.startswith("6.5-"))
    assert all(len(g.runs) <= 8 for g in groups.values())
    assert {g.title for g in groups.values()} == set(QUESTIONS.values())
    assert alone(runs, groups.values()) == []


def test_variants_are_compared_with_the_run_they_vary_and_lone_runs_are_left_out():
    original_variants = ("variant-6.2-linear-inertia-2", "variant-6.5-comb-2-as-thesis")
    runs = {  # the thesis's scenarios and the two first variants (later variants would join their groups)
        name: parameters
        for name, parameters in scenario_parameters().items()
        if not name.startswith("variant-") or name in original_variants
    }
    groups = by_stem(group_runs(runs))
    inertia = groups["variant-6.2-linear"]
    assert inertia.runs == ("6.2-linear", "variant-6.2-linear-inertia-2") and inertia.reference == ("6.2-linear",)
    assert "rigid_inertia_scale = 2" in inertia.title
    as_thesis = groups["variant-6.5-comb-2"]
    assert as_thesis.runs == ("6.5-comb-2", "variant-6.5-comb-2-as-thesis")
    assert "frame_change = none" in as_thesis.title
    assert "6.2-linear" in groups["6.2"].runs  # the varied run stays in its family too
    assert "6.4: runs differing in joint_mode" == groups["6.4"].title  # without a question: what differs
    assert alone(runs, groups.values()) == ["7.6.1-joint-coupling", "7.6.2-acceleration", "E-heavy"]
    lone_variant = by_stem(group_runs({"variant-8.1-a": {}, "variant-8.1-b": {"k": 1}}))
    assert lone_variant["variant-8.1"].runs == ("variant-8.1-a", "variant-8.1-b")  # no base: their own family


def test_one_swept_parameter_makes_one_figure_sorted_by_its_value():
    runs = {
        "6.2-linear[k_D=2]": {"shape": "linear", "k_D": 2.0},
        "6.2-linear[k_D=0.5]": {"shape": "linear", "k_D": 0.5},
        "6.2-linear[k_D=10]": {"shape": "linear", "k_D": 10.0},
        "6.2-linear": {"shape": "linear"},
        "6.2-uniform": {"shape": "uniform"},
    }
    groups = by_stem(group_runs(runs))
    sweep = groups["6.2-linear.k_D"]
    assert sweep.runs == ("6.2-linear", "6.2-linear[k_D=0.5]", "6.2-linear[k_D=2]", "6.2-linear[k_D=10]")
    assert sweep.labels == ("k_D = default", "k_D = 0.5", "k_D = 2", "k_D = 10")
    assert sweep.title == "6.2-linear: effect of k_D"
    assert groups["6.2"].runs == ("6.2-linear", "6.2-uniform")  # the plain runs keep their family
    with_defaults = by_stem(group_runs(runs, defaults={"k_D": 1.5}))["6.2-linear.k_D"]
    assert with_defaults.runs[1] == "6.2-linear" and with_defaults.labels[1] == "k_D = 1.5"


def test_a_grid_of_two_parameters_gives_one_figure_per_parameter_and_value_of_the_other():
    runs = {f"6.2-linear-k_D={k}-alpha={a}": {"k_D": float(k), "alpha": a} for k in (1, 2) for a in (0.1, 0.3, 0.5)}
    groups = by_stem(group_runs(runs))
    assert len(groups) == 5
    for a in (0.1, 0.3, 0.5):
        group = groups[f"6.2-linear.k_D.alpha={a}"]
        assert group.runs == (f"6.2-linear-k_D=1-alpha={a}", f"6.2-linear-k_D=2-alpha={a}")
        assert group.labels == ("k_D = 1", "k_D = 2") and group.title == f"6.2-linear: effect of k_D at alpha = {a}"
    for k in (1, 2):
        assert groups[f"6.2-linear.alpha.k_D={k}"].labels == ("alpha = 0.1", "alpha = 0.3", "alpha = 0.5")


def test_runs_named_by_their_parameters_alone_get_a_base_so_no_file_name_starts_empty():
    """cosim sweep --scenario S --grid ... names runs ``k_e=0.02__shape=linear``: no scenario part."""
    runs = {f"k_e={k}__shape={s}": {"k_e": k, "shape": s} for k in (0.02, 0.05) for s in ("linear", "uniform")}
    groups = by_stem(group_runs(runs))
    assert set(groups) == {
        "study.shape.k_e=0.02",
        "study.shape.k_e=0.05",
        "study.k_e.shape=linear",
        "study.k_e.shape=uniform",
    }
    assert groups["study.shape.k_e=0.02"].title == "study: effect of shape at k_e = 0.02"


def test_random_samples_share_one_figure_labelled_with_all_their_values():
    runs = {f"s[a={a},b={b}]": {"a": a, "b": b} for a, b in ((0.1, 7), (0.4, 3), (0.2, 9))}
    (group,) = group_runs(runs)
    assert group.stem == "s.samples" and group.runs == tuple(runs)
    assert group.labels == ("a = 0.1, b = 7", "a = 0.4, b = 3", "a = 0.2, b = 9")


def test_large_groups_are_cut_into_parts_of_at_most_max_curves_each_with_its_reference():
    runs = {f"6.9-run-{i}": {"i": i} for i in range(1, 12)} | {"6.2-base": {}}
    groups = group_runs(runs, max_curves=5, references={"6.9": ["6.2-base"]})
    parts = [g for g in groups if g.stem.startswith("6.9")]
    assert [g.stem for g in parts] == ["6.9-1", "6.9-2", "6.9-3"]
    assert [len(g.runs) for g in parts] == [5, 5, 4]  # 11 runs in 3 nearly equal parts, + the reference
    assert all(g.runs[0] == "6.2-base" and g.title.endswith(f"({i} of 3)") for i, g in enumerate(parts, 1))
    own = [r for g in parts for r in g.runs[1:]]
    assert own == sorted(own, key=natural_key) and len(set(own)) == 11
    with pytest.raises(ValueError, match="max_curves"):
        group_runs(runs, max_curves=1)


def test_name_parts_and_families():
    assert name_parts("6.2-linear[k_D=2,alpha=0.3]") == ("6.2-linear", {"k_D": "2", "alpha": "0.3"})
    assert name_parts("6.2-linear-k_D=2-alpha=-0.3") == ("6.2-linear", {"k_D": "2", "alpha": "-0.3"})
    assert name_parts("base,lam=1e-3") == ("base", {"lam": "1e-3"})
    assert name_parts("6.5-comb-1") == ("6.5-comb-1", {})
    assert name_parts("6.2-linear_k_D=2_alpha=0.3", known=["k_D", "alpha"]) == (
        "6.2-linear",
        {"k_D": "2", "alpha": "0.3"},
    )
    underscored = {f"6.2-linear_k_D={k}": {"shape": "linear", "k_D": k} for k in (1.0, 2.0)}
    (group,) = group_runs(underscored)  # the parameter names come from the summaries
    assert group.stem == "6.2-linear.k_D" and group.labels == ("k_D = 1", "k_D = 2")
    assert [family(n) for n in ("6.3a-uniform", "6.3b-opposite", "7.6.1-joint-coupling", "E-heavy")] == [
        "6.3",
        "6.3",
        "7.6.1",
        "E",
    ]
    assert sorted(["exp-1.5", "exp-10", "exp-1", "exp-0.3"], key=natural_key) == [
        "exp-0.3",
        "exp-1",
        "exp-1.5",
        "exp-10",
    ]

"""``mmnn tune`` (:mod:`mmnn.tuning`): the league's tuning for any scenario.

Most tests drive the procedure with a synthetic run (``_run`` replaced by a
function of the settings) so that the rule is checked exactly and fast; one
runs the real simulator on a 1 s scenario.
"""

from __future__ import annotations

import math

import pytest

from mmnn.cli import main
from mmnn.errors import InvalidParameter, TuningError
from mmnn.experiments import load_scenario
from mmnn.tuning import EFFORT_BOUND, Score, Selection, choose, search_space, tune
from mmnn.tuning import engine as tuning_engine
from mmnn.tuning.plan import plan
from mmnn.tuning.space import TUNABLE, check_spaces, grid, refinements

SHORT = (
    'extends = "{base}"\nname = "{name}"\nduration = 1.0\nmetrics_window = [0.5, 1.0]\n'
)


@pytest.fixture
def short(tmp_path):
    """Two 1 s scenarios, extending paper_a and paper_b (seeds 1 and 1)."""
    paths = []
    for base, name in (("paper_a", "short_a"), ("paper_b", "short_b")):
        path = tmp_path / f"{name}.toml"
        path.write_text(SHORT.format(base=base, name=name))
        paths.append(path)
    return paths


def stable(candidate: Score) -> Score:
    """A doubled run that keeps the candidate's error: stable."""
    return Score({}, False, list(candidate.rms_error_m), [1.0], [1.0])


def score(setting, errors, efforts, none=1.0, diverged=False) -> Score:
    """A synthetic score from its errors [m] and efforts per scenario."""
    return Score(setting, diverged, errors, [none / e for e in errors], efforts)


# -- the rule, on synthetic scores ------------------------------------------


def test_a_setting_over_the_effort_bound_is_never_chosen():
    """The best error with a correction 5x the coupling loses to a bounded one."""
    over = score({"g": 1}, [1e-4, 1e-4], [EFFORT_BOUND + 1.0, 1.0])
    within = score({"g": 2}, [1e-2, 1e-2], [EFFORT_BOUND, EFFORT_BOUND])
    selection = choose([over, within], stable, checks=3)
    assert selection.chosen is within
    assert [m["setting"] for m in selection.margins] == [{"g": 2}]


def test_an_unknown_effort_is_not_within_the_bound():
    """Without the true coupling's RMS the effort bound cannot be kept."""
    assert not score({}, [1e-3], [None]).feasible


def test_the_margin_check_rejects_a_candidate_that_diverges_doubled():
    """Best unstable (diverges doubled), second doubles its error: third chosen."""
    best = score({"g": 1}, [1e-5], [1.0])
    second = score({"g": 2}, [1e-4], [1.0])
    third = score({"g": 3}, [1e-3], [1.0])
    doubled = {
        1: Score({}, True, reason="t = 0.2 s: error bound"),
        2: Score({}, False, [2.01e-4], [1.0], [1.0]),
        3: Score({}, False, [2.0e-3], [1.0], [1.0]),  # exactly 2x: accepted
    }
    selection = choose([best, second, third], lambda c: doubled[c.setting["g"]], 5)
    assert selection.chosen is third
    assert [m["stable"] for m in selection.margins] == [False, False, True]
    assert "diverged" in selection.margins[0]["reason"]


def test_no_stable_candidate_within_the_checks_left_chooses_none():
    """One check left and the best is unstable: nothing is chosen."""
    scores = [score({"g": 1}, [1e-5], [1.0]), score({"g": 2}, [1e-4], [1.0])]
    selection = choose(scores, lambda c: Score({}, True, reason="x"), checks=1)
    assert selection.chosen is None
    assert selection.outcome == "no stable candidate within the budget"


def test_one_setting_shared_by_the_geometric_mean():
    """(100x, 1.5x) has geometric mean 12.2 < 20 of (20x, 20x)."""
    lopsided = score({"g": 1}, [0.01, 1 / 1.5], [1.0, 1.0])
    even = score({"g": 2}, [0.05, 0.05], [1.0, 1.0])
    assert lopsided.score == pytest.approx(math.sqrt(150.0))
    assert choose([lopsided, even], stable, 2).chosen is even


def test_a_reused_run_does_not_charge_the_budget():
    """A doubled setting already run is reused: the check costs no run."""
    scores = [score({"g": 1}, [1e-5], [1.0]), score({"g": 2}, [1e-4], [1.0])]
    selection = Selection(scores, checks=1)
    selection.record(Score({}, True, reason="x"), ran=False)
    assert selection.checks_left == 1 and selection.pending is scores[1]
    selection.record(stable(scores[1]))
    assert selection.chosen is scores[1] and selection.checks_left == 0


def test_without_a_gain_the_best_feasible_is_chosen_unchecked():
    """The feedforward is not in a loop: no margin check, no budget for one."""
    selection = Selection([score({"w": 8}, [1e-3], [1.0])], checks=0, margin=False)
    assert selection.chosen is not None and selection.pending is None


# -- the search spaces ---------------------------------------------------------


def test_every_axis_is_a_setting_of_its_decoupler():
    """No axis names a setting its decoupler does not have."""
    check_spaces()


@pytest.mark.parametrize("budget", [2, 3, 4, 15, 30, 57])
@pytest.mark.parametrize("kind", TUNABLE)
def test_a_plan_fits_its_budget(kind, budget):
    """Grid, refinement and margin checks add up to at most the budget."""
    space = search_space(kind, 1e-3)
    start = {axis.name: "start" for axis in space.axes}
    for p in (plan(space, budget), plan(space, budget, start)):
        assert 1 <= len(p.coarse) and len(p.coarse) + p.refine + p.checks <= budget
        assert p.checks >= (1 if space.gain else 0)
    assert plan(space, budget, start).coarse[0] == start


@pytest.mark.parametrize("dt", [1e-3, 2e-3, 8e-3])
@pytest.mark.parametrize("kind", ["dob", "tde", "eso", "prediction_error"])
def test_cutoffs_stay_below_nyquist_of_the_scenarios_dt(kind, dt):
    """Every grid and refined cut-off, and the cap of a doubled one, < 1/(2 dt)."""
    space = search_space(kind, dt)
    p = plan(space, 30)
    best = p.coarse[-1]  # the top of every log axis
    settings = p.coarse + refinements(space, best, p.counts, p.refine)
    nyquist = 0.5 / dt
    for setting in settings:
        for key in ("cutoff", "bandwidth", "filter_cutoff"):
            assert setting.get(key, 0.0) < nyquist
    if space.gain_cap is not None:
        assert space.gain_cap < nyquist


def test_the_rbf_gain_grid_is_not_the_paper_arms_alone():
    """Five decades of adaptation gain, well around both paper cases' best."""
    values = [s["adaptation_gain"] for s in grid(search_space("rbf", 1e-3), 10)]
    assert min(values) <= 50 and max(values) >= 2e5


# -- the procedure, with a synthetic run -----------------------------------------


def synthetic(calls):
    """A run whose dob error falls with the cut-off.

    Over 100 Hz its effort breaks the bound, over 120 Hz it diverges.
    """

    def run(scenario):
        kind = scenario.decoupler.kind
        cutoff = scenario.decoupler.settings_of("dob").cutoff
        calls.append((scenario.name, kind, scenario.seed, cutoff))
        metrics = {"diverged": False, "coupling_rms_m_s2": 1.0}
        if kind == "none":
            return {**metrics, "rms_error_m": 1e-3, "correction_rms_m_s2": 0.0}
        if kind == "floor":
            return {**metrics, "rms_error_m": 1e-7, "correction_rms_m_s2": 1.0}
        if cutoff > 120.0:
            return {"diverged": True, "t": 0.3, "reason": "error bound"}
        effort = 10.0 if cutoff > 100.0 else 1.0
        return {**metrics, "rms_error_m": 1e-3 / cutoff, "correction_rms_m_s2": effort}

    return run


def test_tune_keeps_the_budget_the_seeds_the_bound_and_the_margin(short, monkeypatch):
    """At most the budget per scenario on the tuning seed; bound and margin kept.

    The synthetic run's best feasible setting of the grid (66 Hz) diverges
    doubled (132 Hz): the next (42 Hz) is chosen. Better errors (105 Hz)
    break the effort bound.
    """
    calls = []
    monkeypatch.setattr(tuning_engine, "_run", synthetic(calls))
    budget = 15
    outcome = tune(short, ["dob"], budget=budget, workers=1)
    for name in ("short_a", "short_b"):
        own = [c for c in calls if c[0] == name and c[1] == "dob" and c[2] == 2]
        assert 0 < len(own) <= budget
    reported = {(c[1], c[2]) for c in calls if c[1] in ("none", "floor")}
    assert reported == {("none", 2), ("none", 1), ("floor", 1)}
    assert outcome.tuning_seeds == [2, 2]
    assert [s.seed for s in outcome.scenarios] == [1, 1]
    dob = outcome.tunings["dob"]
    chosen = dob.selection.chosen
    assert chosen.within_effort and chosen.setting["cutoff"] <= 60.0
    margins = dob.selection.margins
    assert not margins[0]["stable"] and "diverged" in margins[0]["reason"]
    unstable = [m["setting"] for m in margins if not m["stable"]]
    better = [s for s in dob.scores if not s.diverged and s.score > chosen.score]
    assert any(not s.within_effort for s in better)
    assert all(not s.within_effort or s.setting in unstable for s in better)
    assert margins[-1]["stable"] and margins[-1]["setting"] == chosen.setting
    reported = {c[3] for c in calls if c[1] == "dob" and c[2] == 1}
    assert chosen.setting["cutoff"] in reported  # the tuned run, on seed 1
    for entry in outcome.report:
        assert entry["runs"]["dob"]["tuned"]["rms_error_m"] == pytest.approx(
            1e-3 / chosen.setting["cutoff"]
        )


def test_the_tuned_scenario_loads_with_the_chosen_table(short, tmp_path, monkeypatch):
    """tuned_<name>.toml extends its scenario and carries the chosen dob table."""
    monkeypatch.setattr(tuning_engine, "_run", synthetic([]))
    outcome = tune(short, ["dob"], budget=4, workers=1)
    paths = outcome.write(tmp_path)
    assert set(paths) == {
        "tuned_short_a.toml",
        "tuned_short_b.toml",
        "tuning.json",
        "tuning.md",
    }
    for name, source in zip(("short_a", "short_b"), short, strict=True):
        tuned = load_scenario(paths[f"tuned_{name}.toml"])
        assert tuned.name == name and tuned.seed == 1
        table = tuned.decoupler.tables["dob"]
        assert {"cutoff": table.cutoff, "source": table.source} == outcome.chosen["dob"]
        assert tuned.decoupler.kind == load_scenario(source).decoupler.kind
    assert "| short_a (1) | 1000 | dob |" in paths["tuning.md"].read_text()


def test_a_shipped_scenario_is_extended_by_name(monkeypatch, tmp_path):
    """``extends = "paper_a"`` for a shipped scenario."""
    monkeypatch.setattr(tuning_engine, "_run", synthetic([]))
    outcome = tune("paper_a", ["dob"], budget=2, workers=1)
    assert 'extends = "paper_a"\n' in outcome.tuned_toml()


# -- bad requests and the command ------------------------------------------------


@pytest.mark.parametrize(
    ("options", "error"),
    [
        ({"budget": 1}, InvalidParameter),
        ({"workers": 0}, InvalidParameter),
        ({"decouplers": ["rbff"]}, TuningError),
        ({"decouplers": ["floor"]}, TuningError),
        ({"tuning_seed": 1}, TuningError),
        ({"workers": 2, "scheduler": "tcp://127.0.0.1:1"}, TuningError),
    ],
)
def test_bad_requests_are_refused_before_any_run(short, monkeypatch, options, error):
    """Budget < 2, workers < 1, an unknown or untunable type, seed = reporting."""
    calls = []
    monkeypatch.setattr(tuning_engine, "_run", synthetic(calls))
    options = {"decouplers": ["dob"], **options}
    with pytest.raises(error):
        tune(short[0], **options)
    assert calls == []


@pytest.mark.parametrize(
    "flags",
    [["--budget", "1"], ["--workers", "0"], ["--decouplers", "dob", "rbff"]],
)
def test_the_command_refuses_with_one_error_line(short, tmp_path, capsys, flags):
    """One ``mmnn: error:`` line, exit status 1."""
    code = main(["tune", str(short[0]), "--out", str(tmp_path / "o"), *flags])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1 and err[0].startswith("mmnn: error:")


def test_the_command_writes_the_files(short, tmp_path, monkeypatch, capsys):
    """``mmnn tune A --out DIR``: tuned.toml, tuning.json and tuning.md."""
    monkeypatch.setattr(tuning_engine, "_run", synthetic([]))
    out = tmp_path / "out"
    flags = ["--decouplers", "dob", "--budget", "3", "--workers", "1", "--out"]
    assert main(["tune", str(short[0]), *flags, str(out), "--no-progress"]) == 0
    for name in ("tuned.toml", "tuning.json", "tuning.md", "manifest.json"):
        assert (out / name).is_file()
    assert "| short_a (1) | 1000 | dob |" in capsys.readouterr().out


def test_tune_on_the_simulator(short, tmp_path):
    """The real runs: 1 s of paper_a, dob, budget 2; the tuned file runs it."""
    outcome = tune(short[0], ["dob"], budget=2, workers=1)
    dob = outcome.tunings["dob"]
    assert dob.runs_per_scenario <= 2
    row = outcome.table_rows()[0]
    assert row["untuned"] is not None and row["floor"] is not None
    outcome.write(tmp_path)
    tuned = load_scenario(tmp_path / "tuned.toml")
    if dob.chosen is not None:
        assert tuned.decoupler.tables["dob"].cutoff == dob.chosen["cutoff"]
        assert row["tuned"] is not None


@pytest.mark.parametrize(
    ("table", "expected"), [("", 2000.0), ('regressor = "rbf"\n', 20.0)]
)
def test_an_unset_gain_is_doubled_from_the_value_in_force(tmp_path, table, expected):
    """The default's p0 is unset (it depends on the regressor): doubled from it.

    A scenario with no ``initial_covariance`` (as ``mmnn cell`` writes them)
    doubles the regressor's default p0 (1000 with the model regressor, 10
    with the RBF), rather than failing on None.
    """
    from mmnn.networks.settings import PredictionErrorSettings
    from mmnn.tuning.run import doubled

    path = tmp_path / "cell.toml"
    path.write_text(
        'extends = "paper_a_realistic"\nname = "cell"\n'
        f'[decoupler]\ntype = "prediction_error"\n[decoupler.prediction_error]\n{table}'
    )
    scenario = load_scenario(path)
    settings = scenario.decoupler.settings_of("prediction_error")
    assert isinstance(settings, PredictionErrorSettings)
    assert settings.initial_covariance is None

    class Plan:
        space = search_space("prediction_error", scenario.dt)

    class Tuning:
        kind, plan = "prediction_error", Plan

    assert doubled(Tuning, {}, scenario)["initial_covariance"] == expected
    assert doubled(Tuning, {"initial_covariance": 3.0}, scenario) == {
        "initial_covariance": 6.0
    }

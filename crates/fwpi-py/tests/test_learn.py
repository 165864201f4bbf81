"""Specs, learning and agents: the same files and numbers as the command line, and gymnasium."""

import json
import subprocess

import numpy as np
import pytest

import fwpi
from conftest import run


def test_specs_are_the_command_lines(fwpi_bin):
    for name in ("mountain-car", "cart-pole", "wind-farm"):
        for planner in ("stable", "paper"):
            cli = json.loads(run([fwpi_bin, "spec", name, "--planner", planner]))
            assert fwpi.spec(name, planner) == cli


def saved(path):
    v = json.loads(path.read_text())
    v["timings"] = None
    for r in v["diagnostics"]["records"]:
        r["seconds"] = None
    return v


def act_cli(fwpi_bin, agent_path, states):
    lines = "".join(json.dumps({"state": list(map(float, s))}) + "\n" for s in states)
    out = subprocess.run([str(fwpi_bin), "act", "--agent", str(agent_path)], input=lines,
                         capture_output=True, text=True, check=True).stdout
    return [json.loads(l)["action"] for l in out.splitlines()]


def test_agents_go_both_ways_between_python_and_the_command_line(fwpi_bin, shipped_csv, tmp_path):
    spec = fwpi.spec("mountain-car")
    spec_path = tmp_path / "spec.json"
    spec_path.write_text(json.dumps(spec))
    # The same data and seed give the same agent file, from Python and from the command line.
    py_agent = fwpi.learn(shipped_csv, spec, "target", seed=3)
    py_path = tmp_path / "python.json"
    py_agent.save(py_path)
    cli_path = tmp_path / "cli.json"
    run([fwpi_bin, "learn", "--data", shipped_csv, "--spec", spec_path, "--target", "target",
         "--seed", "3", "--out", cli_path])
    assert saved(py_path) == saved(cli_path)
    # Arrays in, the same agent as the CSV.
    rows = np.genfromtxt(shipped_csv, delimiter=",", names=True, dtype=None, encoding="utf-8")
    data = {}
    for m in ("target", "source-a", "source-b"):
        r = rows[rows["member"] == m]
        data[m] = (np.c_[r["position"], r["velocity"]], r["force"].reshape(-1, 1),
                   np.c_[r["next_position"], r["next_velocity"]])
    arrays_path = tmp_path / "arrays.json"
    fwpi.learn(data, spec_path, "target", seed=3).save(arrays_path)
    assert saved(arrays_path) == saved(py_path)
    # Saved in Python, acting in the command line; saved by the command line, acting in Python.
    states = np.random.default_rng(0).uniform([-1.1, -0.07], [0.55, 0.07], (25, 2))
    from_cli = fwpi.Agent.load(cli_path)
    expected = [py_agent.act(s).tolist() for s in states]
    assert act_cli(fwpi_bin, py_path, states) == expected
    assert [from_cli.act(s).tolist() for s in states] == expected


def test_an_agent_from_gymnasium_data_reaches_gymnasiums_goal():
    gymnasium = pytest.importorskip("gymnasium")
    from fwpi import gym as fgym

    data = fgym.mountain_car_fleet(seed=0)
    assert [len(d[0]) for d in data.values()] == [20, 100, 100]
    agent = fwpi.learn(data, fwpi.spec("mountain-car"), "target", seed=0)
    env = gymnasium.make("MountainCarContinuous-v0")
    for episode in range(3):
        steps, reached, _ = fgym.run_episode(agent, env, seed=episode)
        assert reached, f"episode {episode}: not at the goal after {steps} steps"


def test_cart_pole_fleet_sets_each_members_pole():
    gymnasium = pytest.importorskip("gymnasium")
    from fwpi import gym as fgym

    data = fgym.cart_pole_fleet(seed=1, samples=(3, 4, 4))
    # The same state and force move a heavier pole differently.
    env = gymnasium.make("CartPole-v1")
    env.reset(seed=0)
    s, a, n = data["source-b"]
    u = env.unwrapped
    u.masspole, u.total_mass, u.polemass_length = 0.5, 1.5, 0.25
    u.state = s[0].copy()
    env.step(int(a[0, 0] > 0))
    assert np.array_equal(np.asarray(u.state, dtype=float), n[0])
    assert set(np.unique(np.concatenate([d[1] for d in data.values()]))) <= {-10.0, 10.0}


def test_learning_errors_are_value_errors(shipped_csv):
    spec = fwpi.spec("mountain-car")
    with pytest.raises(ValueError, match='no member "nobody"'):
        fwpi.learn(shipped_csv, spec, "nobody")
    bad = json.loads(json.dumps(spec))
    bad["learn"]["policy_iteration"]["gamma"] = 1.0
    with pytest.raises(ValueError, match="γ = 1"):
        fwpi.learn(shipped_csv, bad, "target")
    bad = json.loads(json.dumps(spec))
    bad["state"][0]["scael"] = 1.0
    with pytest.raises(ValueError, match="unknown field"):
        fwpi.learn(shipped_csv, bad, "target")
    with pytest.raises(ValueError, match="target_type"):
        fwpi.learn(shipped_csv, spec, "target", target_type="oracle-ish")
    with pytest.raises(ValueError, match="2-d"):
        fwpi.learn({"target": (np.zeros((2, 2, 2)), np.zeros((2, 1)), np.zeros((2, 2)))}, spec, "target")
    with pytest.raises(ValueError, match="expected 2"):
        fwpi.learn({"target": (np.zeros((3, 3)), np.zeros((3, 1)), np.zeros((3, 3)))}, spec, "target")
    with pytest.raises(ValueError):
        fwpi.spec("moon-car")
    agent = fwpi.learn(shipped_csv, spec, "target")
    with pytest.raises(ValueError, match="expected 2"):
        agent.act([0.1])
    with pytest.raises(ValueError):
        fwpi.Agent.load("/nonexistent/agent.json")


def test_learn_fleet_gives_every_member_the_agent_of_its_own_learn():
    data = fwpi.simulate("mountain-car", samples=[12, 12, 12], seed=3)
    spec = fwpi.spec("mountain-car")
    agents = fwpi.learn_fleet(data, spec, target_type="fleet", seed=1)
    assert list(agents) == list(data)
    states = [[-0.5, 0.0], [-1.0, 0.03], [0.3, -0.05]]
    for member in ("target", list(data)[2]):
        alone = fwpi.learn(data, spec, member, target_type="fleet", seed=1)
        for s in states:
            assert np.array_equal(agents[member].act(s), alone.act(s))
    with pytest.raises(TypeError, match="target"):
        fwpi.learn(data, spec, None)


def test_learn_fleet_reports_each_member_once_and_the_agents_are_the_same(shipped_csv):
    spec = fwpi.spec("mountain-car")
    states = [[-0.5, 0.0], [-1.0, 0.03], [0.3, -0.05]]
    for source in (fwpi.simulate("mountain-car", samples=[12, 12, 12], seed=3), shipped_csv):
        done = []
        agents = fwpi.learn_fleet(source, spec, seed=1, progress=done.append)
        plain = fwpi.learn_fleet(source, spec, seed=1)
        # One call per member, after its agent: counted 1 … M in the order they finished.
        assert sorted(d["member"] for d in done) == sorted(agents)
        assert [d["done"] for d in done] == list(range(1, len(agents) + 1))
        assert all(d["members"] == len(agents) and d["ok"] is True for d in done)
        for member, agent in agents.items():
            for s in states:
                assert np.array_equal(agent.act(s), plain[member].act(s))

    def stop(step):
        raise KeyboardInterrupt("enough")

    with pytest.raises(KeyboardInterrupt, match="enough"):
        fwpi.learn_fleet(fwpi.simulate("mountain-car", samples=[8, 8, 8]), spec, progress=stop)
    with pytest.raises(TypeError, match="^progress"):
        fwpi.learn_fleet(fwpi.simulate("mountain-car", samples=[8, 8, 8]), spec, progress=3)


def test_learn_fleet_with_nearest_sources():
    data = fwpi.simulate("mountain-car", samples=[12, 12, 12], seed=3)
    agents = fwpi.learn_fleet(data, fwpi.spec("mountain-car"), sources="nearest-1")
    assert list(agents) == list(data)
    for agent in agents.values():
        # Two members in each fleet model: the target and its nearest source.
        assert all(len(c) == 2 for c in agent.correlations)
    with pytest.raises(ValueError, match="^sources"):
        fwpi.learn_fleet(data, fwpi.spec("mountain-car"), sources="nearest-0")


def test_agent_act_takes_batches_and_keeps_float32():
    data = fwpi.simulate("mountain-car", samples=[12, 12, 12], seed=3)
    agent = fwpi.learn(data, fwpi.spec("mountain-car"), "target")
    states = np.array([[-0.5, 0.0], [-1.0, 0.03], [0.3, -0.05]])
    batch = agent.act(states)
    assert batch.shape == (3, 1) and batch.dtype == np.float64
    for row, state in zip(batch, states):
        assert np.array_equal(row, agent.act(state))
    assert agent.act(states.astype(np.float32)).dtype == np.float32
    assert agent.act(states[0].astype(np.float32)).dtype == np.float32
    assert agent.act(np.zeros((0, 2))).shape == (0, 1)
    with pytest.raises(ValueError, match="^state"):
        agent.act(np.zeros((2, 2, 2)))


def test_episodes_report_their_return_and_evaluate_policy_summarises():
    gymnasium = pytest.importorskip("gymnasium")
    from fwpi import gym as fgym

    agent = fwpi.learn(fgym.mountain_car_fleet(seed=0), fwpi.spec("mountain-car"), "target")
    env = gymnasium.make("MountainCarContinuous-v0")
    episode = fgym.run_episode(agent, env, seed=0)
    # +100 at the goal, less 0.1·a² per step: an episode that reaches it has a positive return.
    assert episode.terminated and 0 < episode.episode_return < 100
    assert fgym.run_episode(agent, env, seed=0, observation_to_state=lambda o: o) == episode
    mean, std = fgym.evaluate_policy(agent, env, n_episodes=3)
    assert 0 < mean < 100 and std >= 0
    with pytest.raises(ValueError, match="n_episodes"):
        fgym.evaluate_policy(agent, env, n_episodes=0)


def test_a_learn_stopped_at_its_iteration_cap_warns_and_says_so():
    data = fwpi.simulate("mountain-car", samples=[12, 12, 12], seed=3)
    spec = fwpi.spec("mountain-car")
    spec["learn"]["policy_iteration"]["max_iterations"] = 1
    with pytest.warns(UserWarning, match="iteration cap"):
        agent = fwpi.learn(data, spec, "target")
    assert not agent.converged and not agent.diverged
    assert isinstance(agent.contraction_violated, bool)


def test_a_spec_without_support_derives_its_planner_settings(fwpi_bin, shipped_csv, tmp_path):
    spec = fwpi.spec("mountain-car")
    del spec["support"]
    agent = fwpi.learn(shipped_csv, spec, "target", seed=2)
    derived = agent.derived_settings
    assert derived["design"] == {"kind": "grid", "points_per_dim": [20, 20]}
    assert derived["hold"] >= 1 and derived["lengthscales"] == derived["spacing"]
    assert [lo for lo, _ in derived["support_box"]] == [-1.1, -1.0]
    # The command line derives the same settings and prints them.
    spec_path = tmp_path / "spec.json"
    spec_path.write_text(json.dumps(spec))
    out = subprocess.run([str(fwpi_bin), "learn", "--data", str(shipped_csv), "--spec",
                          str(spec_path), "--target", "target", "--seed", "2", "--out",
                          str(tmp_path / "cli.json")], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "derived planner settings" in out.stderr and "grid 20×20" in out.stderr
    assert json.loads((tmp_path / "cli.json").read_text())["diagnostics"]["derived"] == derived
    # A spec that gives its support has nothing derived.
    assert fwpi.learn(shipped_csv, fwpi.spec("mountain-car"), "target").derived_settings is None
    # Derived settings need the stable planner.
    spec["planner"] = "paper"
    with pytest.raises(ValueError, match="stable"):
        fwpi.learn(shipped_csv, spec, "target")


def test_a_declared_limit_reaches_the_agent_file(shipped_csv, tmp_path):
    spec = fwpi.spec("mountain-car")
    spec["state"][0]["limit"] = {"low": -1.2, "stops": ["velocity"]}
    agent = fwpi.learn(shipped_csv, spec, "target", seed=1)
    path = tmp_path / "agent.json"
    agent.save(path)
    limits = json.loads(path.read_text())["layout"]["limits"]
    assert limits == [{"dim": 0, "low": -1.2, "stops": [1]}]
    assert fwpi.Agent.load(path).act(np.array([-1.0, 0.0])).shape == (1,)
    spec["state"][0]["limit"] = {"low": -1.2, "stops": ["speed"]}
    with pytest.raises(ValueError, match="speed"):
        fwpi.learn(shipped_csv, spec, "target")


def test_an_icm_of_rank_one_from_python_trusts_every_near_copy():
    # Three cars identical to the target as sources: a rank-1 ICM (one latent shared by the fleet) can put all
    # of them near a correlation of one with the target; the fleet kernel's Σρ² ≤ 1 cannot.
    one = fwpi.simulate("mountain-car", samples=[40, 40, 40], seed=5)
    target = list(one)[0]
    data = {"target": one[target]}
    for k, seed in enumerate((6, 7, 8)):
        data[f"copy{k}"] = fwpi.simulate("mountain-car", samples=[60, 60, 60], seed=seed)[target]
    spec = fwpi.spec("mountain-car")
    spec["learn"]["model"]["icm_rank"] = 1
    icm = fwpi.learn(data, spec, "target", target_type="icm", seed=1)
    fleet = fwpi.learn(data, spec, "target", target_type="fleet", seed=1)
    for c_icm, c_fleet in zip(icm.correlations, fleet.correlations):
        rho_icm = np.asarray(c_icm)[0, 1:]
        rho_fleet = np.asarray(c_fleet)[0, 1:]
        assert np.sum(rho_fleet**2) <= 1 + 1e-9
        assert np.sum(rho_icm**2) > 1.5, rho_icm
    spec["learn"]["model"]["icm_rank"] = 0
    with pytest.raises(ValueError, match="icm_rank"):
        fwpi.learn(data, spec, "target", target_type="icm")


def test_learn_reports_the_fits_progress_and_the_agent_is_the_same(shipped_csv):
    spec = fwpi.spec("mountain-car")
    data = fwpi.simulate("mountain-car", samples=[12, 30, 30], seed=4)
    states = [[-0.5, 0.0], [-1.0, 0.03], [0.3, -0.05]]
    for source in (data, shipped_csv):
        steps = []
        agent = fwpi.learn(source, spec, "target", seed=2, progress=steps.append)
        plain = fwpi.learn(source, spec, "target", seed=2)
        for s in states:
            assert np.array_equal(agent.act(s), plain.act(s))
        # One fit per output dimension (Δposition, Δvelocity), each counting from 1, its best
        # never falling.
        firsts = [k for k, step in enumerate(steps) if step["evaluation"] == 1]
        assert len(firsts) == 2 and firsts[0] == 0
        for output, (a, b) in enumerate(zip(firsts, firsts[1:] + [len(steps)])):
            fit = steps[a:b]
            assert all(s["output"] == output for s in fit)
            assert [s["evaluation"] for s in fit] == list(range(1, len(fit) + 1))
            assert all(x["best"] <= y["best"] for x, y in zip(fit, fit[1:]))
            assert all(s["best"] >= s["value"] and s["starts"] == 1 for s in fit)


def test_an_exception_in_the_progress_hook_is_raised_when_learning_ends():
    calls = []

    def stop(step):
        calls.append(step)
        raise KeyboardInterrupt("enough")

    data = fwpi.simulate("mountain-car", samples=[10, 20, 20])
    with pytest.raises(KeyboardInterrupt, match="enough"):
        fwpi.learn(data, fwpi.spec("mountain-car"), "target", progress=stop)
    assert len(calls) == 1
    with pytest.raises(TypeError, match="^progress"):
        fwpi.learn(data, fwpi.spec("mountain-car"), "target", progress=3)

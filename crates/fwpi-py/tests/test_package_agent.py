"""Agent as a stable-baselines3-shaped policy, and agents that pickle."""

import pickle

import numpy as np
import pytest

import fwpi


@pytest.fixture(scope="module")
def agent(shipped_csv):
    return fwpi.learn(shipped_csv, fwpi.spec("mountain-car"), "target")


def test_predict_is_act_in_stable_baselines3s_shape(agent):
    obs = np.array([-0.5, 0.01], dtype=np.float32)
    action, state = agent.predict(obs)
    assert state is None
    assert action.shape == (1,) and action.dtype == np.float32
    assert np.array_equal(action, agent.act(obs))
    batch = np.array([[-0.5, 0.01], [0.3, -0.02], [-1.0, 0.0]], dtype=np.float32)
    actions, state = agent.predict(batch, state=None, episode_start=np.ones(3, bool),
                                   deterministic=True)
    assert state is None and actions.shape == (3, 1)
    assert np.array_equal(actions, agent.act(batch))
    # A deterministic policy: deterministic=False is the same greedy action.
    assert np.array_equal(agent.predict(batch, deterministic=False)[0], actions)
    with pytest.raises(ValueError, match="expected 2"):
        agent.predict(np.zeros(3))


def test_an_agent_pickles_to_the_same_policy(agent, tmp_path):
    back = pickle.loads(pickle.dumps(agent))
    assert repr(back) == repr(agent) and back.target_type == agent.target_type
    states = np.random.default_rng(0).uniform([-1.2, -0.07], [0.6, 0.07], (50, 2))
    assert np.array_equal(back.act(states), agent.act(states))
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    agent.save(str(a))
    back.save(str(b))
    assert a.read_text() == b.read_text()


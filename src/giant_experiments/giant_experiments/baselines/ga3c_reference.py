"""One-time tool: record GA3C-CADRL reference pairs with the ORIGINAL code, for our parity test.

Run once, in a throwaway venv that has TensorFlow and the gym-collision-avoidance 0.0.3 wheel
(``pip install tensorflow-cpu==2.18.0 && pip install --no-deps WHEEL``); never needed at run
time and never a requirement of this project::

    /tmp/tfvenv/bin/python src/giant_experiments/giant_experiments/baselines/ga3c_reference.py \
        --wheel WHEEL --out src/giant_experiments/giant_experiments/models/ga3c_cadrl.parity.npz

It stores two sets of pairs:

* ``net_*``: random raw inputs (B, 138) across the trained ranges (0..19 other agents, closest
  last) and the probabilities of the checkpoint's own TensorFlow graph (``Softmax:0``) --
  checks our numpy forward pass.
* ``obs_*``: random world states (host pose, goal, radius, preferred speed; 0..24 other agents
  with positions, velocities, radii) run through the package's own pipeline: ``Agent`` +
  ``OtherAgentsStatesSensor`` (closest last, 19 observed, as the authors evaluate this
  checkpoint) -> observation vector -> ``GA3CCADRLPolicy`` -> action [speed, heading change]
  -- checks our observation builder, agent ordering and action decoding end to end.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import types
from pathlib import Path

import numpy as np

try:  # as a plain script (throwaway venv) or as part of the package
    from ga3c_checkpoint import CHECKPOINT, read_wheel
except ImportError:  # pragma: no cover - package import path
    from giant_experiments.baselines.ga3c_checkpoint import CHECKPOINT, read_wheel

MAX_OTHERS = 19
_CONFIG = '''
from gym_collision_avoidance.envs.config import Config as Base
class Cfg(Base):
    """The authors' evaluation settings for GA3C-CADRL-10 (IROS18)."""
    def __init__(self):
        self.MAX_NUM_AGENTS_IN_ENVIRONMENT = 20
        self.MAX_NUM_OTHER_AGENTS_OBSERVED = 19
        Base.__init__(self)
        self.EVALUATE_MODE, self.TRAIN_MODE, self.DT = True, False, 0.1
        self.AGENT_SORTING_METHOD = "closest_last"
'''


def net_inputs(n: int, seed: int) -> np.ndarray:
    """(n, 138) raw inputs: random host states and 0..19 other agents, closest last."""
    rng = np.random.default_rng(seed)
    x = np.zeros((n, 1 + 4 + MAX_OTHERS * 7), dtype=np.float32)
    for b in range(n):
        k = int(rng.integers(0, MAX_OTHERS + 1)) if b >= 2 else b
        r = rng.uniform(0.2, 0.8)
        x[b, :5] = [k, rng.uniform(0.0, 10.0), rng.uniform(-np.pi, np.pi),
                    rng.uniform(0.5, 2.0), r]
        rows = []
        for _ in range(k):
            p = rng.uniform(-6.0, 6.0, 2)
            ro = rng.uniform(0.1, 0.8)
            rows.append([p[0], p[1], *rng.uniform(-1.5, 1.5, 2), ro, r + ro,
                         np.hypot(*p) - r - ro])
        rows.sort(key=lambda q: -q[6])
        if rows:
            x[b, 5:5 + 7 * k] = np.asarray(rows, dtype=np.float32).ravel()
    return x


def graph_probs(wheel: str, inputs: np.ndarray) -> np.ndarray:
    """``Softmax:0`` of the checkpoint's own graph for raw ``inputs``."""
    import tensorflow.compat.v1 as tf

    tf.disable_eager_execution()
    index, shard, meta, _ = read_wheel(wheel)
    with tempfile.TemporaryDirectory() as d:
        prefix = str(Path(d) / "network_01900000")
        for suffix, blob in ((".index", index), (".data-00000-of-00001", shard),
                             (".meta", meta)):
            Path(prefix + suffix).write_bytes(blob)
        graph = tf.Graph()
        with graph.as_default():
            sess = tf.Session(graph=graph)
            tf.train.import_meta_graph(prefix + ".meta", clear_devices=True).restore(sess, prefix)
            return sess.run(graph.get_tensor_by_name("Softmax:0"),
                            feed_dict={graph.get_tensor_by_name("X:0"): inputs})


def package_pairs(n: int, seed: int, max_k: int = 24) -> dict[str, np.ndarray]:
    """World states through gym-collision-avoidance's own Agent, sensor and policy."""
    cfg = Path(tempfile.mkdtemp()) / "ga3c_cfg.py"
    cfg.write_text(_CONFIG)
    os.environ["GYM_CONFIG_PATH"], os.environ["GYM_CONFIG_CLASS"] = str(cfg), "Cfg"
    # The package registers gym environments on import; gym itself is not needed here.
    gym, envs, reg = (types.ModuleType(m) for m in ("gym", "gym.envs", "gym.envs.registration"))
    reg.register = lambda *a, **k: None
    gym.envs, envs.registration = envs, reg
    sys.modules.update({"gym": gym, "gym.envs": envs, "gym.envs.registration": reg})
    from gym_collision_avoidance.envs import Config
    from gym_collision_avoidance.envs.agent import Agent
    from gym_collision_avoidance.envs.dynamics.UnicycleDynamics import UnicycleDynamics
    from gym_collision_avoidance.envs.policies.GA3CCADRLPolicy import GA3CCADRLPolicy
    from gym_collision_avoidance.envs.policies.StaticPolicy import StaticPolicy
    from gym_collision_avoidance.envs.sensors.OtherAgentsStatesSensor import (
        OtherAgentsStatesSensor,
    )

    assert Config.AGENT_SORTING_METHOD == "closest_last"
    rng = np.random.default_rng(seed)
    host, counts = np.zeros((n, 7)), np.zeros(n, int)
    others = np.zeros((n, max_k, 5))
    vec = np.zeros((n, 138), np.float32)
    probs, actions = np.zeros((n, 11), np.float32), np.zeros((n, 2))
    policy = None
    for c in range(n):
        k = [0, 1, 3, max_k][c] if c < 4 else int(rng.integers(0, max_k + 1))
        hx, hy = rng.uniform(-3, 3, 2)
        g, th = rng.uniform(-8, 8, 2), rng.uniform(-np.pi, np.pi)
        r = 0.2 if c % 2 else rng.uniform(0.2, 0.6)
        vp = 1.0 if c % 2 else rng.uniform(0.5, 1.5)
        if c == 1:
            g = np.array([hx + 0.05, hy - 0.02])            # almost at the goal
        a0 = Agent(hx, hy, g[0], g[1], r, vp, th, GA3CCADRLPolicy, UnicycleDynamics,
                   [OtherAgentsStatesSensor], 0)
        if policy is None:
            a0.policy.initialize_network()
            policy = a0.policy
        a0.policy = policy
        agents = [a0]
        for j in range(k):
            p = np.array([hx, hy]) + rng.uniform(-6, 6, 2)
            ro = 0.2 if c % 3 else rng.uniform(0.1, 0.5)
            aj = Agent(p[0], p[1], p[0], p[1], ro, 1.0, 0.0, StaticPolicy, UnicycleDynamics,
                       [], j + 1)
            aj.vel_global_frame = rng.uniform(-1, 1, 2)
            agents.append(aj)
            others[c, j] = [p[0], p[1], *aj.vel_global_frame, ro]
        host[c], counts[c] = [hx, hy, th, g[0], g[1], r, vp], k
        a0.dynamics_model.update_ego_frame()
        a0.sense(agents, 0, None)
        obs = a0.get_observation_dict(agents)
        v = np.hstack([obs[s].flatten() for s in Config.STATES_IN_OBS
                       if s not in Config.STATES_NOT_USED_IN_POLICY])
        vec[c] = policy.nn.crop_x(v[None])[0]
        probs[c] = policy.nn.predict_p(vec[c][None])[0]
        actions[c] = policy.find_next_action(obs, agents, 0)
    return {"obs_host": host, "obs_others": others, "obs_counts": counts, "obs_inputs": vec,
            "obs_probs": probs, "obs_actions": actions}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Record GA3C-CADRL parity pairs (TensorFlow).")
    ap.add_argument("--wheel", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--n-net", type=int, default=48)
    ap.add_argument("--n-obs", type=int, default=40)
    ap.add_argument("--seed", type=int, default=1900000)
    a = ap.parse_args(argv)
    x = net_inputs(a.n_net, a.seed)
    arrays = {"net_inputs": x, "net_probs": graph_probs(a.wheel, x).astype(np.float32)}
    arrays.update(package_pairs(a.n_obs, a.seed + 1))
    arrays["source"] = np.array(f"TensorFlow graph and gym-collision-avoidance 0.0.3 code, "
                                f"{CHECKPOINT}")
    np.savez_compressed(a.out, **arrays)
    print(f"wrote {a.out}: " + ", ".join(f"{k}{tuple(v.shape)}" for k, v in arrays.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Stable-Baselines3's PPO on gymnasium's Pendulum-v1, configured as `learner pendulum` configures
this project's PPO (learner/src/pendulum.rs, `PendulumRun::default`), writing the same JSON lines.

    pip install stable-baselines3 gymnasium matplotlib
    python3 learner/bench/sb3_pendulum.py --seeds 5 --out out/pendulum/sb3.jsonl

Each update line holds implementation, seed, update, timesteps, ep_return_mean (the last 100
finished episodes), kl, explained_variance, clip_fraction, std; each seed ends with a line of
final_return: the mean return of the policy's mean action over 10 evaluation episodes.
"""

import argparse
import json
import time

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy


class Log(BaseCallback):
    def __init__(self, out, seed):
        super().__init__()
        self.out, self.seed, self.update, self.t0 = out, seed, 0, time.time()

    def _on_step(self):
        return True

    def _on_rollout_start(self):
        # Called before each rollout after the first: the previous update has been logged by now.
        if self.update > 0:
            self._write()

    def _write(self):
        eps = [e["r"] for e in self.model.ep_info_buffer]
        kv = self.model.logger.name_to_value
        self.out.write(json.dumps({
            "implementation": "sb3",
            "seed": self.seed,
            "update": self.update,
            "timesteps": int(self.model.num_timesteps),
            "ep_return_mean": float(np.mean(eps)) if eps else None,
            "kl": float(kv.get("train/approx_kl", float("nan"))),
            "explained_variance": float(kv.get("train/explained_variance", float("nan"))),
            "clip_fraction": float(kv.get("train/clip_fraction", float("nan"))),
            "std": float(torch.exp(self.model.policy.log_std.detach()).mean()),
            "wall_s": time.time() - self.t0,
        }) + "\n")
        self.out.flush()
        self.t0 = time.time()

    def _on_rollout_end(self):
        self.update += 1


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--timesteps", type=int, default=100_000)
    ap.add_argument("--out", default="out/pendulum/sb3.jsonl")
    a = ap.parse_args()
    torch.set_num_threads(1)
    with open(a.out, "w") as out:
        for seed in range(a.seeds):
            env = make_vec_env("Pendulum-v1", n_envs=4, seed=seed)
            model = PPO(
                "MlpPolicy", env, n_steps=1024, batch_size=1024, n_epochs=10, learning_rate=1e-3,
                gamma=0.9, gae_lambda=0.95, clip_range=0.2, ent_coef=0.0, vf_coef=0.5,
                max_grad_norm=0.5, normalize_advantage=True, seed=seed, verbose=0,
                policy_kwargs=dict(net_arch=dict(pi=[64, 64], vf=[64, 64]),
                                   activation_fn=torch.nn.ELU, ortho_init=False, log_std_init=0.0),
            )
            log = Log(out, seed)
            model.learn(total_timesteps=a.timesteps, callback=log)
            log._write()  # the last update
            eval_env = make_vec_env("Pendulum-v1", n_envs=1, seed=10_000 + seed)
            final, _ = evaluate_policy(model, eval_env, n_eval_episodes=10, deterministic=True)
            out.write(json.dumps({"implementation": "sb3", "seed": seed, "final_return": float(final),
                                  "timesteps": int(model.num_timesteps)}) + "\n")
            out.flush()
            print(f"sb3 seed {seed}: final return {final:.1f}", flush=True)


if __name__ == "__main__":
    main()

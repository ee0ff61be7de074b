#!/usr/bin/env python3
"""One PPO update in PyTorch, the same computation as the learner's `Ppo::update` (burn), for
`learner bench-vs-torch`: actor and critic MLPs with ELU, a Gaussian head with a learned
log-std, GAE done beforehand, `epochs x minibatches` passes with the clipped surrogate, the
clipped value loss, the entropy bonus, gradient-norm clipping and Adam, and the KL of each
minibatch (for the adaptive learning rate). Synthetic rollout data; the shapes come from the
command line. Prints one JSON line: {"torch_samples_per_s": ..., "update_s_median": ...}.

Install torch for it with `pip install torch --index-url https://download.pytorch.org/whl/cpu`.
"""
import argparse
import json
import statistics
import time

import torch
from torch import nn


def mlp(inp, hidden, out):
    layers, d = [], inp
    for h in hidden:
        layers += [nn.Linear(d, h), nn.ELU()]
        d = h
    layers.append(nn.Linear(d, out))
    return nn.Sequential(*layers)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--obs-dim", type=int, required=True)
    p.add_argument("--act-dim", type=int, required=True)
    p.add_argument("--hidden", type=str, default="512,512,128")
    p.add_argument("--samples", type=int, required=True)
    p.add_argument("--epochs", type=int, default=5)
    p.add_argument("--minibatches", type=int, default=4)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--threads", type=int, default=2)
    a = p.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    hidden = [int(h) for h in a.hidden.split(",")]
    actor, critic = mlp(a.obs_dim, hidden, a.act_dim), mlp(a.obs_dim, hidden, 1)
    log_std = nn.Parameter(torch.zeros(a.act_dim))
    params = list(actor.parameters()) + list(critic.parameters()) + [log_std]
    opt = torch.optim.Adam(params, lr=1e-3, eps=1e-5)
    n = a.samples
    obs = torch.randn(n, a.obs_dim)
    with torch.no_grad():
        old_mean = actor(obs)
        old_std = log_std.exp()
        act = old_mean + old_std * torch.randn(n, a.act_dim)
        old_logp = torch.distributions.Normal(old_mean, old_std).log_prob(act).sum(1)
        old_v = critic(obs).squeeze(1)
    adv = torch.randn(n)
    ret = old_v + adv
    clip, vclip, vcoef, ecoef = 0.2, 0.2, 1.0, 0.006
    mb = n // a.minibatches
    times = []
    for _ in range(a.repeats):
        t0 = time.perf_counter()
        for _ in range(a.epochs):
            perm = torch.randperm(n)
            for k in range(a.minibatches):
                i = perm[k * mb:(k + 1) * mb]
                ab = adv[i]
                ab = (ab - ab.mean()) / (ab.std(unbiased=False) + 1e-8)
                mean = actor(obs[i])
                std = log_std.exp()
                dist = torch.distributions.Normal(mean, std)
                logp = dist.log_prob(act[i]).sum(1)
                ratio = (logp - old_logp[i]).exp()
                surr = torch.min(ratio * ab, ratio.clamp(1 - clip, 1 + clip) * ab)
                v = critic(obs[i]).squeeze(1)
                vc = old_v[i] + (v - old_v[i]).clamp(-vclip, vclip)
                vloss = torch.max((v - ret[i]) ** 2, (vc - ret[i]) ** 2).mean()
                ent = dist.entropy().sum(1).mean()
                loss = -surr.mean() + vcoef * vloss - ecoef * ent
                with torch.no_grad():
                    kl = (log_std - old_std.log() + (old_std ** 2 + (old_mean[i] - mean) ** 2)
                          / (2 * std ** 2) - 0.5).sum(1).mean().item()
                    clipped = ((ratio - 1).abs() > clip).float().mean().item()
                opt.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(params, 1.0)
                opt.step()
                _ = (kl, clipped)
        times.append(time.perf_counter() - t0)
    med = statistics.median(times)
    print(json.dumps({"torch_samples_per_s": n / med, "update_s_median": med,
                      "update_s": times, "torch_version": torch.__version__,
                      "threads": a.threads}))


if __name__ == "__main__":
    main()

"""Returns and advantages: pure tensor functions over time-major (T, N) batches.

Conventions (shared by every function here):
- ``rewards[t]`` is the reward for the step taken at t; ``next_values[t]`` is V(s_{t+1}), the value of
  the observation that step led to (for the last step of an episode, its final observation).
- ``terminated[t]``: s_{t+1} is terminal, so nothing is bootstrapped from it (discount 0).
- ``truncated[t]``: the episode was cut off at s_{t+1} (time limit); V(s_{t+1}) *is* bootstrapped, but
  no return flows back across the episode boundary.
So the per-step discount is ``gamma_t = gamma * (1 - terminated[t])`` and the recursion continues only
while ``not (terminated[t] or truncated[t])``: bootstrapping is right by construction.
"""

from __future__ import annotations

import torch


def _check(name: str, x: torch.Tensor, ndim: int = 2) -> None:
    if x.ndim != ndim:
        raise ValueError(f"{name} must have rank {ndim} (T, N), got shape {tuple(x.shape)}")


def gae(
    rewards: torch.Tensor,
    values: torch.Tensor,
    next_values: torch.Tensor,
    terminated: torch.Tensor,
    truncated: torch.Tensor,
    gamma: float,
    lam: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Generalised advantage estimation (Schulman et al. 2016, https://arxiv.org/abs/1506.02438).

    delta_t = r_t + gamma_t V(s_{t+1}) - V(s_t),   gamma_t = gamma * (1 - terminated_t)
    A_t     = delta_t + gamma * lam * c_t * A_{t+1},   c_t = (1 - terminated_t)(1 - truncated_t),  A_T = 0
    Returns (advantages, value targets = advantages + values), each (T, N).
    Equivalently the lambda-return G_t = r_t + gamma_t [(1 - lam) V(s_{t+1}) + lam G_{t+1}] within an episode.
    """
    for name, x in (("rewards", rewards), ("values", values), ("next_values", next_values)):
        _check(name, x)
    _check("terminated", terminated)
    _check("truncated", truncated)
    not_term = 1.0 - terminated.float()
    cont = not_term * (1.0 - truncated.float())
    deltas = rewards + gamma * not_term * next_values - values
    adv = torch.zeros_like(rewards)
    running = torch.zeros_like(rewards[0])
    for t in range(rewards.shape[0] - 1, -1, -1):
        running = deltas[t] + gamma * lam * cont[t] * running
        adv[t] = running
    return adv, adv + values


def nstep(
    rewards: torch.Tensor,
    terminated: torch.Tensor,
    truncated: torch.Tensor,
    gamma: float,
    available: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """n-step returns of windows, (n, B): column b holds the steps t, t+1, ..., t+n-1 of one env
    from a step t (a replay builds them when it samples, ``data/replay.py``).

    The window runs over m <= n steps: while steps are ``available`` (stored, in order, within the
    replay; step 0 always is) and up to its first terminated or truncated step, never past it.
        G = sum_{k<m} gamma^k r_{t+k}
    Returns (G (B,), m (B,) long). The n-step target is G + gamma^m (1 - terminated_{t+m-1}) V(s_{t+m}):
    a termination within the window cuts the bootstrap, a truncation keeps it (rule 1). This is the
    one n-step formula: replays and ``Transitions.fold`` (per-step rewards combined first) use it.
    """
    _check("rewards", rewards)
    _check("terminated", terminated)
    _check("truncated", truncated)
    done = terminated.bool() | truncated.bool()
    # step k is summed when steps 0..k are available and none of steps 0..k-1 ended the episode
    go = torch.cat([torch.ones_like(done[:1]), ~done[:-1]], 0)
    if available is not None:
        go = go & available.bool()
    alive = go.cummin(0).values
    discounts = rewards.new_tensor([gamma**k for k in range(rewards.shape[0])])
    ret = (torch.where(alive, rewards, 0.0) * discounts[:, None]).sum(0)
    return ret, alive.sum(0)


def discounted(
    rewards: torch.Tensor,
    terminated: torch.Tensor,
    truncated: torch.Tensor,
    gamma: float,
    next_values: torch.Tensor | None = None,
) -> torch.Tensor:
    """Reward-to-go, (T, N): G_t = r_t + gamma_t G_{t+1} within an episode.

    At a truncation (or the end of the batch) the tail is V(s_{t+1}) from ``next_values`` when given,
    else 0 (Monte-Carlo REINFORCE). At a termination the tail is 0.
    """
    _check("rewards", rewards)
    not_term = 1.0 - terminated.float()
    cont = not_term * (1.0 - truncated.float())
    tail = next_values if next_values is not None else torch.zeros_like(rewards)
    out = torch.zeros_like(rewards)
    running = torch.zeros_like(rewards[0])
    for t in range(rewards.shape[0] - 1, -1, -1):
        boot = tail[t] * not_term[t]
        following = running if t < rewards.shape[0] - 1 else boot
        running = rewards[t] + gamma * (cont[t] * following + (1.0 - cont[t]) * boot)
        out[t] = running
    return out


def gae_continuing(
    rewards: torch.Tensor,
    values: torch.Tensor,
    next_values: torch.Tensor,
    valid: torch.Tensor,
    gamma: float,
    lam: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """GAE of a reward stream that does not stop at episode ends (no termination or truncation cut),
    per env along time: RND's non-episodic intrinsic return (Burda et al. 2018,
    https://arxiv.org/abs/1810.12894, section 2.3).

    With every step valid this is ``gae`` with ``terminated`` and ``truncated`` all False. A step with
    ``valid`` False (the step a vector env spends resetting after an episode ended: obs[t] is the
    final observation, obs[t + 1] the reset one; or a FIRE pressed after a lost life) is a link of
    the stream's path with no reward and no discount, passed through whole (lambda 1):

        A_t = V(s_{t+1}) - V(s_t) + A_{t+1}                                     (valid_t False)
        A_t = r_t + gamma V(s_{t+1}) - V(s_t) + gamma lam A_{t+1}              (valid_t True)

    so an episode's last step bootstraps from V(final observation), whose value target is the return
    of the next episode's first observation: the same rule inside a rollout and at its end (where the
    reset observation comes only with the next rollout), with V of the final observation trained (the
    learners fit the second head on every step, valid or not; no policy loss uses an invalid step).
    When V(final) equals V(reset) this is the reset-within-the-step return of the references (OpenAI's
    RND code, CleanRL's ``ppo_rnd_envpool.py``). Returns (advantages, value targets = advantages +
    values), each (T, N).
    """
    for name, x in (("rewards", rewards), ("values", values), ("next_values", next_values)):
        _check(name, x)
    _check("valid", valid)
    ok = valid.bool()
    adv = torch.zeros_like(rewards)
    running = torch.zeros_like(rewards[0])
    for t in range(rewards.shape[0] - 1, -1, -1):
        link = next_values[t] - values[t] + running
        step = rewards[t] + gamma * next_values[t] - values[t] + gamma * lam * running
        running = torch.where(ok[t], step, link)
        adv[t] = running
    return adv, adv + values


def two_stream_gae(
    rewards: torch.Tensor,
    values: torch.Tensor,
    next_values: torch.Tensor,
    terminated: torch.Tensor,
    truncated: torch.Tensor,
    gamma: float,
    rewards2: torch.Tensor,
    values2: torch.Tensor,
    next_values2: torch.Tensor,
    valid: torch.Tensor,
    gamma2: float,
    lam: float,
    coef: float,
    coef2: float,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Advantages of two reward streams with a value head each (Burda et al. 2018, section 2.3):
    stream 1 episodic (``gae``: a termination cuts it, a truncation bootstraps), stream 2 continuing
    (``gae_continuing``: no episode cut, own discount ``gamma2``), both with the same ``lam``;
    A = coef * A1 + coef2 * A2. Returns (A, value targets G1 = A1 + V1, G2 = A2 + V2), each (T, N).
    """
    adv1, ret1 = gae(rewards, values, next_values, terminated, truncated, gamma, lam)
    adv2, ret2 = gae_continuing(rewards2, values2, next_values2, valid, gamma2, lam)
    return coef * adv1 + coef2 * adv2, ret1, ret2

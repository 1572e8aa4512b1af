"""The flow-matching action expert (pi0's recipe, in pure torch).

A velocity field ``v(a_sigma, sigma, c)`` over flattened, normalised action chunks, trained with
``|| v(sigma a1 + (1 - sigma) a0, sigma, c) - (a1 - a0) ||^2`` where ``a0`` is Gaussian noise and ``a1``
the demo's chunk. ``sigma`` is drawn from a Beta distribution that favours the noisy end (sigma near
0), where the field is hardest to learn; sampling integrates ``flow_steps`` Euler steps from noise.
"""

from __future__ import annotations

import torch
from torch import nn

from dexbev.config import NOISE_SCALE
from dexbev.policies.flow.configuration import PolicyConfig


class FlowExpert(nn.Module):
    def __init__(self, cfg: PolicyConfig):
        super().__init__()
        self.cfg = cfg
        a_dim = cfg.chunk_steps * cfg.state_dim
        self.net = nn.Sequential(
            nn.Linear(a_dim + cfg.width + 1, 2 * cfg.width),
            nn.SiLU(),
            nn.Linear(2 * cfg.width, 2 * cfg.width),
            nn.SiLU(),
            nn.Linear(2 * cfg.width, a_dim),
        )
        a, b = cfg.time_beta
        self.time_distribution = torch.distributions.Beta(torch.tensor(float(a)), torch.tensor(float(b)))

    def velocity(self, a_sigma: torch.Tensor, sigma: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([a_sigma, c, sigma[:, None]], dim=-1))

    def sample_times(self, n: int, device) -> torch.Tensor:
        return (self.cfg.time_max * (1.0 - self.time_distribution.sample((n,)))).to(device)

    def loss(self, a1: torch.Tensor, c: torch.Tensor, weight: torch.Tensor | None = None) -> torch.Tensor:
        """Flow-matching loss of normalised chunks ``a1`` (B, D); ``weight`` (B, D) masks entries (empty arm slots)."""
        a0 = torch.randn_like(a1)
        if weight is not None:  # masked entries are zero in input and target, so they cannot leak into the rest
            a1, a0 = a1 * weight, a0 * weight
        sigma = self.sample_times(a1.shape[0], a1.device)
        a_sigma = sigma[:, None] * a1 + (1 - sigma[:, None]) * a0
        err = (self.velocity(a_sigma, sigma, c) - (a1 - a0)) ** 2
        if weight is None:
            return err.mean()
        return (err * weight).sum() / weight.sum().clamp_min(1.0)

    @torch.inference_mode()
    def sample(
        self, c: torch.Tensor, generator: torch.Generator | None = None, noise_scale: float = NOISE_SCALE
    ) -> torch.Tensor:
        """Euler integration of the flow from ``noise_scale`` times Gaussian noise (1: as trained; 0: from the
        noise's mean, a deterministic chunk; in between, a lower sampling temperature)."""
        a = noise_scale * torch.randn(
            c.shape[0], self.cfg.chunk_steps * self.cfg.state_dim, generator=generator, device=c.device
        )
        n = self.cfg.flow_steps
        # The first layer's context part is the same at every step: W [a, c, s] + b = W_a a + (W_c c + b) + W_s s.
        first, rest = self.net[0], self.net[1:]
        a_dim = a.shape[1]
        context = nn.functional.linear(c, first.weight[:, a_dim:-1], first.bias)
        w_action, w_sigma = first.weight[:, :a_dim], first.weight[:, -1]
        for k in range(n):
            a = a + rest(nn.functional.linear(a, w_action) + context + (k / n) * w_sigma) / n
        return a

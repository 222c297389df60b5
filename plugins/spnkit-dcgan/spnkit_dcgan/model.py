"""DCGAN on 36 x 36 occupancy grids and semantic inpainting by optimising z.

Architecture as in the DGSM paper (Sec. V): the discriminator has three stride-2
5x5 convolutions (18x18x64, 9x9x128, 5x5x256) and one dense layer; the generator
mirrors it with fractionally strided convolutions from z (size 100, uniform in
[-1, 1]); batch norm (not on D's input layer nor G's output, as in DCGAN), ReLU in G,
LeakyReLU(0.2) in D, Adam (lr 2e-4, beta1 0.5). Cells 0 / 1 / 2 (unknown / empty /
occupied) are the paper's 0 / 0.5 / 1, scaled to [-1, 1] for a tanh output.

Completion (Yeh et al., CVPR 2017): for each grid find
``z* = argmin |M * (G(z) - x)|_1 + lambda * log(1 - D(G(z)))`` (the non-saturating
form ``-log D(G(z))`` is used) with Adam, z clipped to [-1, 1], then fill the masked
cells from ``G(z*)`` (nearest of the three levels). ``lambda`` is chosen from a small
grid by completion accuracy on held-out training grids with edge-square masks.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch import nn

SIZE = 36
Z_DIM = 100
LEVELS = (-1.0, 0.0, 1.0)  # unknown, empty, occupied (the paper's 0, 0.5, 1, scaled)


def _encode(grids: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.asarray(grids, dtype=np.float32) - 1.0).unsqueeze(1)


def _decode(images: torch.Tensor) -> np.ndarray:
    v = images.squeeze(1).detach().cpu().numpy()
    return np.where(v < -0.5, 0, np.where(v < 0.5, 1, 2)).astype(np.int8)


class Generator(nn.Module):
    """z (B, 100) -> grid (B, 1, 36, 36) in [-1, 1]."""

    def __init__(self, z_dim: int = Z_DIM, width: int = 64) -> None:
        super().__init__()
        self.project = nn.Sequential(
            nn.Linear(z_dim, 4 * width * 5 * 5, bias=False),
            nn.BatchNorm1d(4 * width * 5 * 5),
            nn.ReLU(True),
        )
        self.width = width
        self.deconv = nn.Sequential(
            nn.ConvTranspose2d(4 * width, 2 * width, 5, 2, 2, bias=False),  # 5 -> 9
            nn.BatchNorm2d(2 * width),
            nn.ReLU(True),
            nn.ConvTranspose2d(2 * width, width, 5, 2, 2, output_padding=1, bias=False),  # -> 18
            nn.BatchNorm2d(width),
            nn.ReLU(True),
            nn.ConvTranspose2d(width, 1, 5, 2, 2, output_padding=1),  # -> 36
            nn.Tanh(),
        )

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        h = self.project(z).view(-1, 4 * self.width, 5, 5)
        return self.deconv(h)


class Discriminator(nn.Module):
    """grid (B, 1, 36, 36) -> logit (B,): 18x18x64, 9x9x128, 5x5x256, dense."""

    def __init__(self, width: int = 64) -> None:
        super().__init__()
        self.features = nn.Sequential(
            nn.Conv2d(1, width, 5, 2, 2),
            nn.LeakyReLU(0.2, True),
            nn.Conv2d(width, 2 * width, 5, 2, 2, bias=False),
            nn.BatchNorm2d(2 * width),
            nn.LeakyReLU(0.2, True),
            nn.Conv2d(2 * width, 4 * width, 5, 2, 2, bias=False),
            nn.BatchNorm2d(4 * width),
            nn.LeakyReLU(0.2, True),
        )
        self.dense = nn.Linear(4 * width * 5 * 5, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.dense(self.features(x).flatten(1)).squeeze(1)


def _edge_masks(n: int, rng: np.random.Generator, size: int = SIZE) -> np.ndarray:
    side = size // 2
    masks = np.zeros((n, size, size), dtype=bool)
    far = size - side
    for i in range(n):
        o = int(rng.integers(0, far + 1))
        r, c = [(0, o), (o, far), (far, o), (o, 0)][int(rng.integers(0, 4))]
        masks[i, r : r + side, c : c + side] = True
    return masks


class DCGANCompletion:
    """Completion baseline: DCGAN + inpainting; ``fit(grids)`` / ``complete(grids_with_-1)``.

    ``width``: channels of D's first convolution (64 in the paper; D has width, 2x, 4x;
    G mirrors it); CPU cost grows with its square. ``epochs``, ``batch_size``, ``lr``,
    ``beta1``: GAN training. ``steps`` and
    ``step_lr``: Adam iterations on z per completion. ``lambdas``: perceptual-loss
    weights tried on ``n_val`` held-out training grids (not used to train the GAN);
    the best is kept in ``lambda_``. ``quick`` shrinks epochs / steps / lambdas for
    smoke runs (and halves the width). ``threads`` sets ``torch.set_num_threads``
    (default: leave as is; on a busy 2-core machine 1 is much faster than 2).
    """

    name = "dcgan"
    representations = ("cartesian",)

    def __init__(
        self,
        width: int = 64,
        epochs: int = 25,
        batch_size: int = 64,
        lr: float = 2e-4,
        beta1: float = 0.5,
        steps: int = 300,
        step_lr: float = 0.03,
        lambdas: Sequence[float] = (0.0, 0.01, 0.1),
        n_val: int = 96,
        chunk: int = 512,
        seed: int = 0,
        quick: bool = False,
        threads: int | None = None,
    ) -> None:
        if quick:
            epochs, steps, lambdas, n_val = min(epochs, 5), min(steps, 100), (0.0, 0.1), 48
            width = max(8, width // 2)
        if epochs < 0 or steps < 0 or batch_size < 2:
            raise ValueError(
                f"need epochs >= 0, steps >= 0, batch_size >= 2; got {epochs}, {steps}, {batch_size}"
            )
        self.width = width
        self.epochs, self.batch_size, self.lr, self.beta1 = epochs, batch_size, lr, beta1
        self.steps, self.step_lr, self.lambdas = steps, step_lr, tuple(lambdas)
        self.n_val, self.chunk, self.seed, self.threads = n_val, chunk, seed, threads
        self.lambda_: float | None = None
        self.generator_: Generator | None = None
        self.discriminator_: Discriminator | None = None
        self.history_: list[dict[str, float]] = []
        self.params_: dict[str, Any] = {}

    def __repr__(self) -> str:
        return (
            f"DCGANCompletion(width={self.width}, epochs={self.epochs}, steps={self.steps}, "
            f"lambdas={self.lambdas})"
        )

    # ------------------------------------------------------------------ training
    def fit(self, train_grids: np.ndarray) -> DCGANCompletion:
        """Train the GAN on ``(N, 36, 36)`` grids in {0, 1, 2}, then choose lambda."""
        g = np.asarray(train_grids)
        if g.ndim != 3 or g.shape[1:] != (SIZE, SIZE):
            raise ValueError(f"DCGAN needs grids of shape (N, {SIZE}, {SIZE}); got {g.shape}")
        if g.min() < 0 or g.max() > 2:
            raise ValueError("training grids must hold only 0 (unknown), 1 (empty), 2 (occupied)")
        if self.threads:
            torch.set_num_threads(self.threads)
        rng = np.random.default_rng(self.seed)
        torch.manual_seed(self.seed)
        order = rng.permutation(len(g))
        n_val = min(self.n_val, len(g) // 5) if len(self.lambdas) > 1 else 0
        val, train = g[order[:n_val]], g[order[n_val:]]
        if len(train) < 2:
            raise ValueError(f"DCGAN needs at least 2 training grids; got {len(train)}")
        t0 = time.perf_counter()
        self._train_gan(_encode(train), rng)
        fit_s = time.perf_counter() - t0
        scores = {}
        if n_val:
            masks = _edge_masks(n_val, rng)
            masked = np.where(masks, -1, val).astype(np.int8)
            for lam in self.lambdas:
                filled = self._inpaint(masked, lam)
                scores[lam] = float(np.mean(filled[masks] == val[masks]))
            self.lambda_ = max(scores, key=lambda k: (scores[k], -k))
        else:
            self.lambda_ = self.lambdas[0]
        self.params_ = {
            "width": self.width,
            "epochs": self.epochs,
            "steps": self.steps,
            "lambda": self.lambda_,
            "lambda_scores": {str(k): v for k, v in scores.items()},
            "train_seconds": fit_s,
        }
        return self

    def _train_gan(self, x: torch.Tensor, rng: np.random.Generator) -> None:
        gen, disc = Generator(width=self.width), Discriminator(width=self.width)
        opt_g = torch.optim.Adam(gen.parameters(), lr=self.lr, betas=(self.beta1, 0.999))
        opt_d = torch.optim.Adam(disc.parameters(), lr=self.lr, betas=(self.beta1, 0.999))
        bce = nn.BCEWithLogitsLoss()
        gen.train()
        disc.train()
        n = len(x)
        bs = min(self.batch_size, n)
        for epoch in range(self.epochs):
            perm = torch.from_numpy(rng.permutation(n))
            d_sum = g_sum = 0.0
            n_batches = 0
            for lo in range(0, n - bs + 1, bs):
                real = x[perm[lo : lo + bs]]
                z = torch.rand(bs, Z_DIM) * 2 - 1
                fake = gen(z)
                opt_d.zero_grad()
                d_loss = bce(disc(real), torch.ones(bs)) + bce(disc(fake.detach()), torch.zeros(bs))
                d_loss.backward()
                opt_d.step()
                opt_g.zero_grad()
                g_loss = bce(disc(fake), torch.ones(bs))
                g_loss.backward()
                opt_g.step()
                d_sum, g_sum, n_batches = (
                    d_sum + d_loss.item(),
                    g_sum + g_loss.item(),
                    n_batches + 1,
                )
            self.history_.append(
                {
                    "epoch": epoch,
                    "d_loss": d_sum / max(n_batches, 1),
                    "g_loss": g_sum / max(n_batches, 1),
                }
            )
        gen.eval()
        disc.eval()
        for p in list(gen.parameters()) + list(disc.parameters()):
            p.requires_grad_(False)
        self.generator_, self.discriminator_ = gen, disc

    # ---------------------------------------------------------------- completion
    def _inpaint(self, masked: np.ndarray, lam: float) -> np.ndarray:
        out = masked.copy()
        gen_z = torch.Generator().manual_seed(self.seed + 1)
        for lo in range(0, len(masked), self.chunk):
            part = masked[lo : lo + self.chunk]
            known = torch.from_numpy(part != -1).unsqueeze(1).float()
            target = _encode(np.clip(part, 0, 2))
            z = (torch.rand(len(part), Z_DIM, generator=gen_z) * 2 - 1).requires_grad_(True)
            opt = torch.optim.Adam([z], lr=self.step_lr)
            for _ in range(self.steps):
                opt.zero_grad()
                img = self.generator_(z)
                context = (known * (img - target).abs()).flatten(1).sum(1)
                perceptual = nn.functional.softplus(-self.discriminator_(img))
                (context + lam * perceptual).sum().backward()
                opt.step()
                with torch.no_grad():
                    z.clamp_(-1, 1)
            with torch.no_grad():
                filled = _decode(self.generator_(z))
            out[lo : lo + self.chunk] = np.where(part == -1, filled, part)
        return out

    def complete(self, grids: np.ndarray) -> np.ndarray:
        """Fill the ``-1`` cells of ``(N, 36, 36)`` grids; known cells are returned unchanged."""
        if self.generator_ is None:
            raise RuntimeError("DCGANCompletion.complete called before fit")
        g = np.asarray(grids)
        if g.ndim != 3 or g.shape[1:] != (SIZE, SIZE):
            raise ValueError(f"DCGAN completes grids of shape (N, {SIZE}, {SIZE}); got {g.shape}")
        if g.size and (g.min() < -1 or g.max() > 2):
            raise ValueError("grids to complete must hold -1 (masked), 0, 1 or 2")
        g = g.astype(np.int8)
        if self.threads:
            torch.set_num_threads(self.threads)
        return self._inpaint(g, float(self.lambda_))

    def sample(self, n: int, seed: int = 0) -> np.ndarray:
        """``n`` grids generated from random z (for figures)."""
        if self.generator_ is None:
            raise RuntimeError("DCGANCompletion.sample called before fit")
        z = torch.rand(n, Z_DIM, generator=torch.Generator().manual_seed(seed)) * 2 - 1
        with torch.no_grad():
            return _decode(self.generator_(z))

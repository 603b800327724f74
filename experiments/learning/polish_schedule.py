"""How ``polish`` chose its step-size schedule and default ``lr``: a sweep on smooth and kinked problems.

    python experiments/learning/polish_schedule.py

Starts are the optimum plus Gaussian noise (sigma 0.1 and 0.5 in a [-5, 5]^10 box), as a polish
after a population search would see them; 3 x 32 rows, 200 steps, float64. Prints the median final
value per schedule (rows) and ``lr`` (columns).
"""

from __future__ import annotations

import torch

from torchiso.workflows.polish import LR_DECAYS, polish

D = 10
LRS = (0.003, 0.01, 0.03)


def problems() -> dict[str, tuple]:
    shift = torch.linspace(-2, 2, D, dtype=torch.float64)
    cond = 10 ** torch.linspace(0, 4, D, dtype=torch.float64)
    return {
        "ellipsoid (cond 1e4)": (lambda x: (cond * (x - shift) ** 2).sum(-1), shift),
        "rosenbrock": (lambda x: (100 * (x[..., 1:] - x[..., :-1] ** 2) ** 2
                                  + (1 - x[..., :-1]) ** 2).sum(-1), torch.ones(D, dtype=torch.float64)),
        "l1 (kinked)": (lambda x: (x - shift).abs().sum(-1), shift),
        "max + sphere (kinked)": (lambda x: (x - shift).abs().amax(-1) + ((x - shift) ** 2).sum(-1), shift),
    }


def main() -> None:
    torch.manual_seed(0)
    print("| problem | start sigma | schedule | " + " | ".join(f"lr={lr}" for lr in LRS) + " |")
    print("|---|---|---|" + "---|" * len(LRS))
    for sigma in (0.1, 0.5):
        for name, (fn, opt) in problems().items():
            x = (opt + sigma * torch.randn(3, 32, D, dtype=torch.float64)).clamp(-5, 5)
            for decay in LR_DECAYS:
                cells = [f"{polish(fn, x, -5.0, 5.0, steps=200, lr=lr, lr_decay=decay).f.median():.3g}"
                         for lr in LRS]
                print(f"| {name} | {sigma} | {decay} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()

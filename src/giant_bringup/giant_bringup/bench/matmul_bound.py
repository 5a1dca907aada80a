"""The fastest the PPO update could run on this CPU: its matrix products, and nothing else.

Why: to tell "slack in our code" from "the arithmetic of the paper's network and 10 epochs
on this CPU" when ``giant_bench train`` falls short of a throughput target, this records
every matrix product of one forward and backward pass of actor and critic at the real
minibatch size -- linear layers, attention, and every convolution as the im2col product it
is (forward, gradient of the input, gradient of the weights) -- and times exactly those
products on their own, on random operands, in bfloat16 (the fastest path where the CPU has
AMX tiles or AVX-512 BF16, through oneDNN) and in float32, and the faster of the two per
product. Everything else the update does (activations, pooling, softmax, losses, the
optimiser, gathering the minibatch) is left out, so ``minibatch / (epochs x time)`` bounds
what any implementation of the same network and PPO recipe reaches here.
``peak_gflop_per_s`` is a large square product for scale.
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass

import numpy as np
import torch
from torch.utils._python_dispatch import TorchDispatchMode  # FlopCounterMode's base class

_aten = torch.ops.aten


@dataclass(frozen=True)
class Product:
    """One matrix product: ``batch`` independent (m x k) @ (k x n) products."""

    m: int
    k: int
    n: int
    batch: int = 1

    @property
    def flops(self) -> int:
        return 2 * self.batch * self.m * self.k * self.n


def _conv_products(x_shape, w_shape, out_shape, mask=(False, False)) -> list[Product]:
    """A convolution's forward product, or (``mask``) its input- and weight-gradient ones."""
    positions = int(np.prod(out_shape)) // out_shape[1]          # batch x output positions
    c_out, patch = w_shape[0], int(np.prod(w_shape[1:]))         # patch = c_in/groups x taps
    if not any(mask):
        return [Product(positions, patch, c_out)]
    out = []
    if mask[0]:
        out.append(Product(positions, c_out, patch))             # d input (before col2im)
    if mask[1]:
        out.append(Product(patch, positions, c_out))             # d weight
    return out


class _Recorder(TorchDispatchMode):
    """Collects the matrix products of every aten op that runs while it is active."""

    def __init__(self) -> None:
        super().__init__()
        self.products: Counter[Product] = Counter()

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        out = func(*args, **kwargs)
        if func is _aten.mm.default:
            (m, k), n = args[0].shape, args[1].shape[1]
            self.products[Product(m, k, n)] += 1
        elif func is _aten.addmm.default:
            (m, k), n = args[1].shape, args[2].shape[1]
            self.products[Product(m, k, n)] += 1
        elif func is _aten.bmm.default:
            (b, m, k), n = args[0].shape, args[1].shape[2]
            self.products[Product(m, k, n, b)] += 1
        elif func is _aten.convolution.default:
            for p in _conv_products(args[0].shape, args[1].shape, out.shape):
                self.products[p] += 1
        elif func is _aten.convolution_backward.default:
            grad_out, x, w = args[0], args[1], args[2]
            mask = tuple(args[10])[:2]
            for p in _conv_products(x.shape, w.shape, grad_out.shape, mask):
                self.products[p] += 1
        return out


def update_products(model, obs: dict[str, torch.Tensor]) -> Counter[Product]:
    """The matrix products of one forward + backward pass of ``model``'s critic and actor."""
    with _Recorder() as rec:
        model.critic(obs).sum().backward()
        model.actor(obs).sum().backward()
    model.zero_grad(set_to_none=True)
    return rec.products


def _seconds(p: Product, dtype: torch.dtype, repeats: int) -> float:
    """Median seconds of one product on random operands (contiguous, as fast as it gets)."""
    g = torch.Generator().manual_seed(0)
    shape_a = (p.batch, p.m, p.k) if p.batch > 1 else (p.m, p.k)
    shape_b = (p.batch, p.k, p.n) if p.batch > 1 else (p.k, p.n)
    a = torch.randn(shape_a, generator=g).to(dtype)
    b = torch.randn(shape_b, generator=g).to(dtype)
    op = torch.bmm if p.batch > 1 else torch.mm
    for _ in range(2):
        op(a, b)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        op(a, b)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def products_seconds(products: Counter[Product], dtypes: tuple[torch.dtype, ...],
                     repeats: int = 5) -> float:
    """Seconds for all ``products`` (with their multiplicities), each timed on its own in
    the fastest of ``dtypes``."""
    return sum(count * min(_seconds(p, dt, repeats) for dt in dtypes)
               for p, count in products.items())


def matmul_bound(model, obs: dict[str, torch.Tensor], epochs: int, repeats: int = 5,
                 bf16: bool = True) -> dict:
    """Upper bounds on the update's robot-steps/s from its matrix products alone.

    ``obs`` is one real minibatch (its size sets the product shapes); a robot-step costs
    ``epochs`` forward + backward passes of actor and critic. ``bf16=False`` times float32
    only (``best`` is then float32's): where the CPU has no bfloat16 arithmetic, its
    emulation is tens of times slower and timing it takes minutes.
    """
    batch = len(next(iter(obs.values())))
    products = update_products(model, obs)
    gflop = sum(c * p.flops for p, c in products.items()) / 1e9
    out = {"minibatch": batch, "products": int(sum(products.values())),
           "gflop_per_minibatch": round(gflop, 2)}
    kinds = ({"bf16": (torch.bfloat16,), "fp32": (torch.float32,),
              "best": (torch.bfloat16, torch.float32)} if bf16 else
             {"fp32": (torch.float32,), "best": (torch.float32,)})
    for name, dtypes in kinds.items():
        s = products_seconds(products, dtypes, repeats)
        out[f"{name}_ms_per_minibatch"] = round(1e3 * s, 1)
        out[f"{name}_robot_steps_per_s"] = round(batch / (epochs * s), 1)
    big = Product(4096, 1024, 1024)
    peaks = {"bf16": torch.bfloat16, "fp32": torch.float32} if bf16 else {"fp32": torch.float32}
    for name, dtype in peaks.items():
        out[f"{name}_peak_gflop_per_s"] = round(big.flops / _seconds(big, dtype, repeats) / 1e9)
    return out

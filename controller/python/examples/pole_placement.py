"""Pole placement for θ̈ = a θ + b u, x = [θ̇, θ]: u = −K x with K for two real poles,
s² + b k₁ s + (b k₂ − a) = (s − p₁)(s − p₂). `--slow-ms N` sleeps N ms a step (a controller
that got too slow); `--noise N` adds an unseeded uniform term in [−N, N] to u (a controller that is
not deterministic, which `hil replay` names). Run it with hil run --controller-cmd (docs/wire.md)."""

import argparse
import random
import sys
import time

from fnn_hil_client import Link


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--a", type=float, required=True)
    p.add_argument("--b", type=float, required=True)
    p.add_argument("--poles", type=lambda v: [float(x) for x in v.split(",")], required=True)
    p.add_argument("--slow-ms", type=float, default=0.0)
    p.add_argument("--noise", type=float, default=0.0)
    args = p.parse_args()
    p1, p2 = args.poles
    k = [-(p1 + p2) / args.b, (p1 * p2 + args.a) / args.b]

    def step(x, xdot, x_ref, xdot_ref, t):
        if args.slow_ms:
            time.sleep(args.slow_ms / 1e3)
        u = -(k[0] * x[0] + k[1] * x[1])
        if args.noise:
            u += random.uniform(-args.noise, args.noise)
        return [u]

    wall = time.monotonic()
    answered = Link.from_env().serve(step)
    print(
        f"pole_placement.py: answered {answered} samples with K = {k}; "
        f"CPU {time.process_time():.3f} s of {time.monotonic() - wall:.3f} s",
        file=sys.stderr,
    )


if __name__ == "__main__":
    main()

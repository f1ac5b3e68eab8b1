"""Random half-strip sizes over the range the kinematics tests cover, drawn one way for all of them."""


def random_strip_size(rng):
    """(L1, b, L2/2) of a random strip: L1 0.3-3 m, width 2-45 % of L1, drawn in that order from `rng`."""
    L1 = rng.uniform(0.3, 3.0)
    b = rng.uniform(0.02, 0.45) * L1
    return L1, b, (L1 - 2 * b) / 2

"""The paper's own figures, for the report to set ours beside.

Table 2: mean Pred->GT / GT->Pred over its three vehicles (the paper does not state the
scale; PF-Net's convention, normalised units x 1000, fits its magnitudes). Table 3: mean t1,
t2, t3 in ms over its three vehicles (a GPU machine; Python sampling loop for the original).
"""

from __future__ import annotations

# density: {algorithm: (Pred->GT, GT->Pred)}
TABLE2 = {
    2048: {"original": (1.207, 1.240), "improved": (1.228, 1.180)},
    4048: {"original": (0.864, 1.253), "improved": (0.881, 1.198)},
    6048: {"original": (0.723, 1.242), "improved": (0.746, 1.200)},
    8048: {"original": (0.690, 1.240), "improved": (0.699, 1.238)},
    10048: {"original": (0.640, 1.255), "improved": (0.655, 1.224)},
}

# density: {algorithm: (t1, t2, t3)}, ms, the means of Table 3's three vehicles
TABLE3 = {
    2048: {"original": (271.2, 5.6, 276.8), "improved": (9.0, 5.7, 14.6)},
    4048: {"original": (400.3, 5.9, 406.2), "improved": (8.6, 6.0, 14.6)},
    6048: {"original": (528.6, 6.0, 534.6), "improved": (12.4, 6.0, 18.4)},
    8048: {"original": (643.1, 6.0, 649.1), "improved": (13.9, 5.4, 19.3)},
    10048: {"original": (775.6, 6.0, 781.6), "improved": (15.6, 5.7, 21.3)},
}


def paper_speedup(density: int) -> tuple[float, float]:
    """The paper's (sampling t1, total t3) speedups of the improved over the original."""
    t = TABLE3[density]
    return t["original"][0] / t["improved"][0], t["original"][2] / t["improved"][2]

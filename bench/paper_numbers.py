"""The paper's own numbers (Yang & Barnes 2018), as transcribed in docs/benchmark.md#where-the-numbers-are.

Figure 5 (plane): frame ms, the time ratio to no-AA (rounded to an integer, as printed) and
the L2 error, for no AA, ours, Dorn et al. and supersampling. The row attribution of four rows
is inferred (marked `uncertain`), see docs/benchmark.md. The paper ran on an Intel Core i7-6950X
(10 cores), measured errors at t = 0 on 8-bit images: compare ratios and errors, not ms.
Table 2: the share of the rules in the variants of Figures 1 and 5, and over all 21 frontiers.
"""
from __future__ import annotations

# combination -> {method: (ms, ratio, L2)}; ratio None for no AA (1 by definition)
FIGURE5 = {
    "checkerboard_ripples@plane": {"uncertain": True, "plain": (30, 1, 0.194),
                                   "ours": (54, 2, 0.071), "dorn": (50, 2, 0.102),
                                   "ss": (47, 2, 0.233)},
    "circles_none@plane": {"uncertain": True, "plain": (20, 1, 0.148), "ours": (71, 4, 0.035),
                           "dorn": (39, 2, 0.063), "ss": (67, 3, 0.087)},
    "color_circles_bumps@plane": {"uncertain": True, "plain": (37, 1, 0.098),
                                  "ours": (149, 4, 0.039), "dorn": (56, 2, 0.079),
                                  "ss": (112, 3, 0.061)},
    "fire_bumps@plane": {"uncertain": False, "plain": (39, 1, 0.170), "ours": (698, 18, 0.037),
                         "dorn": (67, 2, 0.136), "ss": (705, 18, 0.037)},
    "quadratic_sine_ripples@plane": {"uncertain": True, "plain": (38, 1, 0.184),
                                     "ours": (81, 2, 0.045), "dorn": (59, 2, 0.094),
                                     "ss": (99, 3, 0.158)},
    "zigzag_ripples@plane": {"uncertain": False, "plain": (57, 1, 0.139), "ours": (77, 1, 0.045),
                             "dorn": (59, 1, 0.072), "ss": (83, 1, 0.122)},
}

# Table 2: shares of dorn / adaptive Gaussian / Monte Carlo / none (exact)
TABLE2_ROWS = {
    "bricks_none@plane": (0.28, 0.00, 0.30, 0.29),
    "checkerboard_ripples@plane": (0.66, 0.34, 0.00, 0.01),
    "circles_none@plane": (0.04, 0.21, 0.71, 0.04),
    "color_circles_bumps@plane": (0.08, 0.47, 0.44, 0.00),
    "fire_bumps@plane": (0.01, 0.07, 0.33, 0.60),
    "quadratic_sine_ripples@plane": (0.13, 0.80, 0.00, 0.08),
    "zigzag_ripples@plane": (0.00, 0.91, 0.01, 0.08),
}
TABLE2_ALL = {"whole": (0.29, 0.15, 0.25, 0.30), "fastest": (0.13, 0.10, 0.00, 0.77),
              "median": (0.20, 0.19, 0.49, 0.13), "slowest": (0.10, 0.27, 0.49, 0.14)}
TABLE2_RHO = {"zero": 0.87, "constant": 0.04, "affine": 0.06}

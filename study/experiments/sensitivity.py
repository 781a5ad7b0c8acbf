"""The sensitivity analysis of Sec. VI on the numbers the paper prints and against Monte Carlo.

:func:`worked_examples` recomputes the Sec. VI-A example (a1 .. dL12z), Case 1 (58) and the Sec. VI-B "five
times" gain, with the alternatives that show which assumption the printed digits need;
:func:`linearization` checks the first-order models (51)+(57) (line pose) and (67)/(69) (cross ratio) against
Monte Carlo on the seeded two-camera rig (``scenes/pose_two_cameras.toml``).
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from study.experiments.pose import cross_ratio_study, line_direction_study, sample_lines
from study.geometry import sensitivity as s
from study.geometry.camera import C1, C2, Intrinsics
from study.geometry.cross_ratio import cross_ratio_distance
from study.world.rig import Rig
from study.geometry.so3 import cross


def worked_examples(rig: Rig) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    """``(line_example table, other examples table, values)`` of Sec. VI-A and VI-B; ``rig`` supplies the random
    lines on which the "Case 2 is the maximum" statement is also tried."""
    P1, P2 = s.EXAMPLE_POINTS1, s.EXAMPLE_POINTS2
    ex = s.line_example()
    a, b, L, dL = ex["a"], ex["b"], ex["L"], ex["dL"]
    # alternatives, to show which assumption the printed digits need
    kmean = float(np.mean([C1.kx, C1.ky, C2.kx, C2.ky]))
    alt_mean = s.case2_error(P1, P2, C1, C2, 0.1, 0.1, kmean)
    gen = ex["general_dL"]
    # unit-length rays instead of P_z = 1
    r1 = s.rays(P1, C1)
    r2 = s.rays(P2, C2)
    au = cross(r1[0] / np.linalg.norm(r1[0]), r1[1] / np.linalg.norm(r1[1])) * [1, 1, -1]
    bu = cross(r2[0] / np.linalg.norm(r2[0]), r2[1] / np.linalg.norm(r2[1])) * [1, 1, -1]
    # rounded intermediates (4 decimals, as printed) fed into (49)
    ar, br = np.round(a, 4), np.round(b, 4)
    Lr = s.line_ratios(ar, br)
    # true (nonlinear) change of (49) under the case-2 perturbation
    pat = s.CASE2_PATTERN.reshape(2, 2, 2) * 0.1
    an, bn = s.line_coefficients(P1 + pat[0], P2 + pat[1], C1, C2)
    Ln = s.line_ratios(an, bn)
    J = ex["jacobian"]
    # the printed intrinsics are rounded to 0.1 px: how far can that rounding (+-0.05) move Lx?
    def lx_with(k1, k2):
        return s.line_ratios(*s.line_coefficients(P1, P2, Intrinsics(*k1), Intrinsics(*k2)))[0]

    lx_round = 0.0
    for cam in (0, 1):
        for j in range(4):
            k = [C1.array.copy(), C2.array.copy()]
            k[cam][j] += 0.05
            lx_round += abs(lx_with(*k) - ex["Lx"])
    worst = bool(np.all(np.sign(J[0]) == s.CASE2_PATTERN) and np.all(np.sign(J[1]) == -s.CASE2_PATTERN))

    base = "(50) with P from (30) (P_z = 1) and 1R2 = I (the text's special case)"
    unit = f"; unit-length rays instead would give {{:.4f}}"
    rows = [
        ("a1", 0.0224, a[0], base + unit.format(au[0])),
        ("a2", 0.0676, a[1], base + unit.format(au[1])),
        ("a3", -0.0039, a[2], base + unit.format(au[2])),
        ("b1", 0.0238, b[0], base + unit.format(bu[0])),
        ("b2", 0.0670, b[1], base + unit.format(bu[1])),
        ("b3", -0.0003, b[2], base + unit.format(bu[2])),
        ("Lx", 2.2518, ex["Lx"], f"(49). Differs in the 4th digit: {ex['Lx']:.4f} from the printed inputs under every "
         f"assumption tried (unit rays give the same ratio; the printed 4-decimal a,b give {Lr[0]:.4f}). The printed "
         f"intrinsics are rounded to 0.1 px, and that rounding alone (+-0.05 px on each of the eight) can move Lx by "
         f"up to {lx_round:.4f}: the difference {abs(ex['Lx'] - 2.2518):.4f} lies within the rounding of the printed "
         "inputs (the paper presumably used its unrounded calibration). Ly, 1L12 and every later number agree"),
        ("Ly", -0.8048, ex["Ly"], "(49)"),
        ("L12x", 0.8688, L[0], "(56)"),
        ("L12y", -0.3105, L[1], "(56)"),
        ("L12z", 0.3858, L[2], "(56)"),
        ("dLx", 0.3064, ex["dLx"], f"(59), e_u = e_v = 0.1 px, k = kx1 = {C1.kx}; k = mean of the four k's gives "
         f"{alt_mean[0]:.4f}; the general (51) with separate kx, ky gives {gen[0]:.4f}; the exact (nonlinear) change "
         f"of (49) is {Ln[0] - ex['Lx']:.4f}. Case 2 is the worst sign pattern here: {worst}"),
        ("dLy", -0.1053, ex["dLy"], f"(59) as dLx; k = mean gives {alt_mean[1]:.4f}; general (51) {gen[1]:.4f}; "
         f"nonlinear {Ln[1] - ex['Ly']:.4f}"),
        ("dL12x", 0.0180, dL[0], "(57) at the reproduced Lx, Ly, dLx, dLy"),
        ("dL12y", -0.0048, dL[1], "(57); the OCR prints 'dL12x' three times: these are dL12x, dL12y, dL12z"),
        ("dL12z", -0.0445, dL[2], "(57)"),
    ]
    df = pd.DataFrame(rows, columns=["quantity", "paper", "reproduced", "note"])
    df["agrees_to_printed_digits"] = [abs(r - p) <= 0.5 * 10 ** -(len(f"{abs(p):.4f}".split(".")[1])) + 1e-12
                                      for p, r in zip(df.paper, df.reproduced)]
    # Case 1 (58) and Sec. VI-B
    e58 = s.case1_error(1.0, 1000.0)
    K1000 = [1000.0, 1000.0, C1.u0, C1.v0], [1000.0, 1000.0, C2.u0, C2.v0]
    J1000 = s.line_pose_jacobian(P1, P2, *K1000)
    g58 = J1000 @ np.ones(8)
    g58_real = J @ np.ones(8)
    r_prev = r = 5.0
    r_de = 50.0
    d_em = 25.0
    gain = float(s.cross_ratio_gain(r_prev, r, r_de))
    d = float(cross_ratio_distance(d_em, d_em, r_prev, r, r_de))
    g = s.cross_ratio_gradient(d_em, d_em, r_prev, r, r_de)
    gp, gc = float(g["r_prev"] * r_prev / d), float(g["r"] * r / d)
    e68p = float(s.cross_ratio_error_eq68(d_em, d, r, r_prev, r_de, {"r_prev": 1.0}) * r_prev / d)
    e68c = float(s.cross_ratio_error_eq68(d_em, d, r, r_prev, r_de, {"r": 1.0}) * r / d)
    other = pd.DataFrame([
        ("eq58_dL", 0.001, e58[0], "(58): dLx = dLy = e_uv/k with e_uv = 1 px, k = 1000 (an identity of (55): the "
         "coefficients sum to 1/k)"),
        ("eq58_general_dLx", 0.001, g58[0], "general (51) at the VI-A points with kx = ky = 1000 for both cameras "
         "(equal k: same as (55))"),
        ("eq58_real_k_dLx", np.nan, g58_real[0], "general (51) at the VI-A points with the real C1/C2 (1/k ~ 0.0004)"),
        ("eq58_real_k_dLy", np.nan, g58_real[1], "as above, dLy"),
        ("vib_gain", 5.0, gain, "(69): r_de/(r^i + r^{i-1}) with r = 5, r_de = 50 px (the text's first 'gain of "
         "r^i/(r^i + r^{i-1})' is a slip; the repeated sentence has r_de)"),
        ("vib_d_ed_mm", np.nan, d, "(43) solved with d_em = 25 mm for both steps: d_ed = d_em r_de / r"),
        ("vib_gain_exact_prev", 5.0, gp, "(67) (= (68) here): d(Delta d/d)/d(Delta r'/r'); (69) neglects r vs r_de"),
        ("vib_gain_exact_cur", -5.0, gc, "(67): d(Delta d/d)/d(Delta r/r); (69) gives -5"),
        ("vib_eq68_prev", 5.0, e68p, "(68) as printed, coefficient of Delta r'/r' (equals (67))"),
        ("vib_eq68_cur", -5.0, e68c, "(68) as printed, coefficient of Delta r/r (equals (67))"),
    ], columns=["quantity", "paper", "reproduced", "note"])
    vals = {q: {"value": float(r), "note": f"paper {p:g}; {n}"} for q, p, r, n in rows}
    vals["eq58_dL"] = {"value": float(e58[0]), "note": "(58) Case 1, e_uv = 1 px, k = 1000: e_uv/k"}
    vals["vib_gain"] = {"value": gain, "note": "(69) gain r_de/(r + r') at r = r' = 5, r_de = 50 px"}
    vals["vib_gain_exact_prev"] = {"value": gp, "note": "first-order (67) gain on Delta r'/r' (69 neglects r)"}
    vals["vib_gain_exact_cur"] = {"value": gc, "note": "first-order (67) gain on Delta r/r"}
    vals["eq59_general_dLx"] = {"value": float(gen[0]), "note": "general (51), separate kx, ky, case-2 pattern 0.1 px"}
    vals["eq59_general_dLy"] = {"value": float(gen[1]), "note": "general (51), separate kx, ky, case-2 pattern 0.1 px"}
    # Case 2 as the maximum: under the linear model the largest |dLx| for |errors| <= e is reached by the
    # sign pattern of the coefficients; check the example and random lines of the rig (general Jacobian)
    ls = sample_lines(rig, 500)
    Jr = s.line_pose_jacobian(ls.points1, ls.points2, rig.cameras[0].intrinsics, rig.cameras[1].intrinsics, rig.R_12)
    match = np.all(np.sign(Jr[:, 0]) == s.CASE2_PATTERN, -1) | np.all(np.sign(Jr[:, 0]) == -s.CASE2_PATTERN, -1)
    vals["case2_is_maximum"] = {"value": worst, "note": "in the VI-A example the case-2 signs equal the signs of "
                                "every coefficient of dLx (and opposite for dLy), so (59) is the linearized maximum; "
                                f"over 500 random lines of our two-camera rig (cameras ~18 deg apart, 1R2 != I) it holds "
                                f"for {match.mean():.0%} of lines: Case 2 is the maximum only for some geometries"}
    vals["eq59_k"] = {"value": float(ex["k"]), "note": "the k in (59) that reproduces the printed dLx, dLy: kx1"}
    vals["example_points"] = {
        "value": [float(x) for x in np.concatenate([np.asarray(P1, float).ravel(), np.asarray(P2, float).ravel()])],
        "note": "the feature points of the VI-A worked example used by every number of it (C1: two points, then C2: "
                "two points, [u, v] each; study.geometry.sensitivity.EXAMPLE_POINTS1/2)"}
    vals["Lx_input_rounding"] = {
        "value": float(lx_round), "note": "first-order bound of how far Lx moves when each of the eight printed "
        "intrinsics (rounded to 0.1 px) moves by its rounding half-unit +-0.05 px: sum of the eight |changes|"}
    # (55)/(59) take one k for kx1, ky1, kx2, ky2 ("are taken as k"), without saying which: every admissible
    # choice (each of the four, their mean lies between) gives a value; the range over them is the reproduction
    ks = {"kx1": C1.kx, "ky1": C1.ky, "kx2": C2.kx, "ky2": C2.ky}
    per_k = {name: s.line_example(k=kv) for name, kv in ks.items()}
    series = {"dLx": [e["dLx"] for e in per_k.values()], "dLy": [e["dLy"] for e in per_k.values()],
              **{f"dL12{c}": [float(e["dL"][i]) for e in per_k.values()] for i, c in enumerate("xyz")}}
    for q, xs in series.items():
        shown = ", ".join(f"{n} {x:.4f}" for n, x in zip(ks, xs))
        txt = (f"(59) with the one k of (55) 'taken as' each of kx1, ky1, kx2, ky2 ({shown}); the mean "
               f"{kmean:.1f} gives a value in between")
        vals[f"{q}_k_lo"] = {"value": float(min(xs)), "note": f"smallest {q} over the admissible k: {txt}"}
        vals[f"{q}_k_hi"] = {"value": float(max(xs)), "note": f"largest {q} over the same admissible k"}
    vals["eq59_k_digits_choice"] = {
        "value": min(ks, key=lambda n: abs(per_k[n]["dLx"] - 0.3064) + abs(per_k[n]["dLy"] + 0.1053)),
        "note": "the one admissible k whose (59) gives the printed dLx = 0.3064, dLy = -0.1053 to the printed digits"}
    # VI-B: "(69) indicates that the main sources of errors ... are the errors in r_e1^i and r_e1^{i-1}": the share of
    # the full first-order (67) variance of d_ed at the VI-B example due to r and r' when every image distance
    # (r', r, r_de) has the same pixel error (d_em comes from the robot, exact here)
    gimg = {x: float(g[x]) for x in ("r_prev", "r", "r_de")}
    share = (gimg["r_prev"] ** 2 + gimg["r"] ** 2) / sum(v ** 2 for v in gimg.values())
    vals["vib_r_error_share"] = {
        "value": round(share, 4),
        "note": f"share of the first-order (67) variance of d_ed due to r^i and r^(i-1) at r = r' = {r:g}, r_de = "
        f"{r_de:g} px, d_em = {d_em:g} mm, the same pixel error on r', r, r_de (gradients "
        + ", ".join(f"{k} {v:.3g} mm/px" for k, v in gimg.items()) + ")"}
    return df, other, vals


def linearization(rig: Rig, trials: int = 60, cr_trials: int = 2000) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    """Monte Carlo against the first-order models: ``(line table, cross-ratio table, values)``; ``trials`` noise
    draws per line, ``cr_trials`` per cross-ratio geometry."""
    _, line = line_direction_study(rig, [0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0], trials)
    line.insert(0, "seed", rig.seed)
    cr = []
    for step in (2.5, 5.0, 10.0, 25.0):
        c = cross_ratio_study(rig, [0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0], [30.0, 50.0, 100.0, 150.0, 200.0], step, cr_trials)
        c.insert(0, "step_mm", step)
        cr.append(c)
    cr = pd.concat(cr, ignore_index=True)
    cr.insert(0, "seed", rig.seed)

    # where does the first-order model hold (MC RMS within 10 % of the prediction)?
    def limit(x, ratio):
        ok = np.abs(ratio - 1) <= 0.1
        bad = ~ok & np.isfinite(ratio)
        return float(np.min(x[bad])) if bad.any() else float(np.max(x))

    lin_line = limit(line.predicted_rms_deg.to_numpy(), line.mc_over_predicted.to_numpy())
    crv = cr[cr.failed == 0]
    lin_cr = limit(crv.pred67_rms_rel.to_numpy(), crv.mc_over_pred67.to_numpy())
    small = cr[(cr.pred67_rms_rel < 0.05) & (cr.r_px < 0.1 * cr.r_de_px) & (cr.failed == 0)]
    mid = cr[(cr.pred67_rms_rel < 0.05) & (cr.r_px >= 0.2 * cr.r_de_px) & (cr.failed == 0)]

    vals = {
        "line_linear_limit_deg": {"value": lin_line, "note": "smallest first-order RMS direction error (deg) at "
                                  "which the Monte-Carlo RMS departs from (51)+(57) by more than 10 %"},
        "cr_linear_limit_rel": {"value": lin_cr, "note": "smallest first-order relative distance error at which "
                                "the Monte-Carlo RMS departs from (67) by more than 10 %"},
        "cr_eq69_ratio_median": {"value": float(np.median(small.mc_over_pred69)), "note": "median MC / (69) RMS "
                                 f"over {len(small)} geometries with r < 0.1 r_de where (67) predicts < 5 %"},
        "cr_eq69_ratio_median_r_ge_0p2_rde": {"value": float(np.median(mid.mc_over_pred69)), "note": "the same for "
                                              "r >= 0.2 r_de: (69) underestimates when r is not << r_de"},
        "cr_eq67_ratio_median": {"value": float(np.median(cr[(cr.pred67_rms_rel < 0.05) & (cr.failed == 0)].mc_over_pred67)),
                                 "note": "median MC / (67) RMS where (67) predicts < 5 %"},
    }
    return line, cr, vals

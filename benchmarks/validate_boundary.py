"""The boundary layer at the grips: where the main crack forms at 1/s, and what σ_N, the network
modulus and the size effect are, under each loading and boundary treatment.

Treatments (``--variants``), each on the realizations of ``build_realization(size, seed)``:

* ``clamped`` — the default: u1 and θ of the nuclei on the faces x1 = 0, D prescribed;
* ``free``    — only u1 of those nuclei (spec §5 read literally);
* ``fixed``   — u1, θ and u2, u3 of those nuclei (rigid plates glued to the faces);
* ``cells``   — clamped, holding every body whose cell touches a loaded face (the on-face
  nuclei and the inner cells that reach the face between them): a rigid plate on the face;
* ``bare``    — no nuclei on the loaded faces (nor on their edges and corners), so the cells
  there are cut by the face, and the plate holds the cut cells (clamped). Different nuclei, so
  a different realization for the same seed: compared unpaired.

Per run: σ_N from the reaction at x1 = D (at 1/s it equals the Eq. (24) maximum to < 0.1 %
wherever the gripped nuclei lie on the faces; with ``cells`` and ``bare`` the gripped nuclei lie
inside and Eq. (24) is low by about twice their mean depth over D), the initial modulus (from
Eq. (24) against u/D, which that offset does not bias), and the main-crack position
(``discrete.localisation.crack_position``: densest tenth of x1/D among facets with final
ω > 0.9). Per (treatment, size): mean σ_N with its 95 % t interval, the count of cracks in the
outer tenth next to a loaded face (x1/D < 0.1 or > 0.9; 0.2 expected for uniform positions)
and in the first layer of cells (within l_min of a face; 2 l_min/D expected), each with its
two-sided Clopper–Pearson 95 % interval and the one-sided binomial p-values against uniform
positions, and the first-layer count over all sizes against the exact sum of the binomials;
paired differences against ``clamped`` where the realization is the same; the log–log slope of
mean σ_N between consecutive sizes, and its paired difference from ``clamped``'s with a
bootstrap interval. Each treatment's runs go into its section of
``benchmarks/results/validate_boundary.json`` (named after it, with ``-h1`` for
``--uniform-field`` and ``-b<b>`` for another thickness), replacing the runs of the same size
and seed and keeping the others.

    python benchmarks/validate_boundary.py --variants clamped,free,fixed,cells,bare --sizes 50,100 --seeds 20
    python benchmarks/validate_boundary.py --variants clamped,cells,bare --sizes 200 --seeds 8
    python benchmarks/validate_boundary.py --variants clamped,cells,bare,fixed --sizes 50 --seeds 20 --uniform-field
    python benchmarks/validate_boundary.py --variants clamped --sizes 50 --seeds 20 --uniform-field --b 20

``--mechanism`` instead measures, without simulating, what makes the layer next to the grips
different (h = 1, static elastic solution at ε = 1e-4 with each treatment's grips): for the
facets of the first free layer (exactly one gripped body) and for the bulk (centroid more than
2 l_min from a loaded face), the count, the mean |n1| (n the facet normal), and the stress
index φ = E0 ε_eq / f_eq(ψ) (the fraction of the facet's elastic limit reached at that strain;
compression 0); the strength of planar cuts S(c) = {gripped bodies of one face} ∪ {nuclei
within c of it}, each separated as a rigid block (every cut facet strained by δ R e1 / l,
tractions from the facet law, maximum over δ of the x1 force over L b), the weakest with
c ≤ l_min against the weakest with 2 l_min ≤ c ≤ D/2; the share of a loaded face's area
on cells that touch it but are not gripped; the depth of the shallowest inner nuclei; and the
distance from a loaded face of the facet that reaches its elastic limit first (largest φ), with
h = 1 and with the random field of the same seed.

    python benchmarks/validate_boundary.py --mechanism --variants clamped,free,fixed,cells,bare --sizes 50,100 --seeds 4
    python benchmarks/validate_boundary.py --thickness 10,20,40,80 --sizes 80 --seeds 3
    python benchmarks/validate_boundary.py --summarize      # the tables again from the stored runs
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from _common import RESULTS, provenance, save

LOADED = ("x1_min", "x1_max")
VARIANTS = {
    "clamped": ({"grip_bodies": "nuclei"}, {}),
    "free": ({"grip": "free", "grip_bodies": "nuclei"}, {}),
    "fixed": ({"grip": "fixed", "grip_bodies": "nuclei"}, {}),
    "cells": ({"grip_bodies": "cells"}, {}),
    "bare": ({"grip_bodies": "cells"}, {"bare_faces": LOADED}),
}


def binomial(k: int, n: int, p: float) -> dict:
    """Count k of n against probability p: two-sided Clopper–Pearson 95 % interval of k/n and
    the one-sided binomial p-values for more (``greater``) and for fewer (``less``) than p n."""
    from scipy.stats import binomtest

    ci = binomtest(k, n, p).proportion_ci(confidence_level=0.95, method="exact")
    return {"count": k, "n": n, "expected": p * n, "fraction": k / n,
            "ci95": [float(ci.low), float(ci.high)],
            "p_value_greater": float(binomtest(k, n, p, alternative="greater").pvalue),
            "p_value_less": float(binomtest(k, n, p, alternative="less").pvalue)}


def mean_ci(x) -> tuple[float, float]:
    from scipy.stats import t

    x = np.asarray(x, float)
    if x.size < 2:
        return float(x.mean()), float("nan")
    return float(x.mean()), float(t.ppf(0.975, x.size - 1) * x.std(ddof=1) / np.sqrt(x.size))


def run_one(variant: str, size_um: float, seed: int, uniform: bool, rate: float,
            thickness_um: float = 10.0) -> dict:
    from ratescale.discrete.localisation import crack_position
    from ratescale.discrete.options import SolverOptions
    from ratescale.discrete.realization import build_realization
    from ratescale.discrete.simulate import simulate

    opts, geo = VARIANTS[variant]
    cpu = time.process_time()
    meso, law, info = build_realization(size=size_um * 1e-6, seed=seed, uniform_field=uniform,
                                        thickness=thickness_um * 1e-6, **geo)
    result = simulate(meso, law, rate, SolverOptions(**opts))
    s, f = result.summary(), result.fields()
    D = float(meso.size[0])
    x1 = f["facet_centroid"][:, 0]
    pos, cracked = crack_position(x1, f["damage_final"], D)
    pos_peak, _ = crack_position(x1, f["damage_at_peak"], D, threshold=0.5)
    return dict(variant=variant, size_um=size_um, seed=seed, uniform_field=uniform,
                thickness_um=thickness_um,
                sigma_n_pa=s["reaction_strength_x1max_pa"],
                sigma_eq24_pa=s["nominal_strength_pa"],
                reaction_x1min_pa=s["reaction_strength_x1min_pa"],
                modulus_pa=s["initial_modulus_pa"], strain_at_peak=s["strain_at_peak"],
                crack_position=pos, cracked_facets=cracked, peak_damage_position=pos_peak,
                n_bodies=s["n_bodies"], n_facets=s["n_facets"], stop_reason=s["stop_reason"],
                h_mean=info["h_mean"], wall_s=s["wall_s"], cpu_s=time.process_time() - cpu)


def cell_summary(runs: list[dict], size_um: float, l_min_um: float = 6.0) -> dict:
    sig = [r["sigma_n_pa"] for r in runs]
    mean, half = mean_ci(sig)
    pos = np.array([r["crack_position"] for r in runs])
    dist = np.minimum(pos, 1 - pos) * size_um  # µm to the nearer loaded face
    e_mean, e_half = mean_ci([r["modulus_pa"] for r in runs])
    return dict(size_um=size_um, runs=len(runs), sigma_n_mean_pa=mean, sigma_n_ci95_pa=half,
                sigma_n_std_pa=float(np.std(sig, ddof=1)) if len(sig) > 1 else float("nan"),
                modulus_mean_pa=e_mean, modulus_ci95_pa=e_half,
                outer_tenth=binomial(int(np.sum(dist < 0.1 * size_um)), len(runs), 0.2),
                outer_fifth=binomial(int(np.sum(dist < 0.2 * size_um)), len(runs), 0.4),
                first_layer=binomial(int(np.sum(dist < l_min_um)), len(runs),
                                     min(1.0, 2 * l_min_um / size_um)),
                crack_positions=pos.tolist(),
                median_cpu_s=float(np.median([r["cpu_s"] for r in runs])))


def pooled_first_layer(cells: list[dict]) -> dict:
    """First-layer cracks over all sizes of a treatment against uniform positions: the count
    is a sum of binomials with different p (2 l_min/D per size), whose exact distribution is the
    convolution of theirs; one-sided p-value for more."""
    from scipy.stats import binom

    pmf = np.array([1.0])
    k = 0
    for c in cells:
        f = c["first_layer"]
        pmf = np.convolve(pmf, binom.pmf(np.arange(f["n"] + 1), f["n"], f["expected"] / f["n"]))
        k += f["count"]
    return {"count": k, "n": int(sum(c["first_layer"]["n"] for c in cells)),
            "expected": float(sum(c["first_layer"]["expected"] for c in cells)),
            "p_value_greater": float(pmf[k:].sum())}


def slopes(cells: list[dict]) -> list[dict]:
    cells = sorted(cells, key=lambda c: c["size_um"])
    return [dict(sizes_um=[a["size_um"], b["size_um"]],
                 slope=float(np.log(b["sigma_n_mean_pa"] / a["sigma_n_mean_pa"])
                             / np.log(b["size_um"] / a["size_um"])))
            for a, b in zip(cells, cells[1:])]


def static_state(meso, law, grip: str, bodies: str, eps: float):
    """Facet strains (m, 3) and the x1 = D reaction stress of the linear-elastic network at
    u/D = eps with the given grips (a vanishing mass shift fixes the free rigid modes)."""
    import scipy.sparse as sp

    from ratescale.discrete import assemble, kinematics
    from ratescale.discrete.linsolve import factorize
    from ratescale.discrete.simulate import gripped_bodies, loading

    B = kinematics.strain_operator(meso)
    K = assemble.stiffness_matrix(B, assemble.stiffness_weights(meso, law.stiffness))
    M = assemble.mass_matrix(meso)
    dofs, vel = loading(meso, 1.0, grip, bodies)
    u = np.zeros(K.shape[0])
    u[dofs] = vel * eps
    free = np.setdiff1d(np.arange(K.shape[0]), dofs)
    A = (K + 1e-12 * K.diagonal().max() / M.diagonal().max() * M)[free][:, free]
    u[free] = factorize(sp.csc_matrix(A)).solve(-(K @ u)[free])
    hi = gripped_bodies(meso, bodies)[1]
    reaction = float(np.sum((K @ u)[6 * hi])) / (meso.size[1] * meso.size[2])
    return (B @ u).reshape(-1, 3), reaction


def stress_index(law, strain) -> np.ndarray:
    """φ = E0 ε_eq / f_eq(ψ) per facet (0 in compression, ψ < ψ0)."""
    en, et = strain[:, 0], np.hypot(strain[:, 1], strain[:, 2])
    eeq = np.sqrt(en**2 + law.alpha * et**2)
    psi = np.arctan2(en, np.sqrt(law.alpha) * et)
    phi = law.E0 * eeq / law.f_eq(np.maximum(psi, law.psi0))
    return np.where(psi < law.psi0, 0.0, phi)


def cut_strength(meso, law, inside: np.ndarray, deltas: np.ndarray) -> float:
    """Largest x1 force over L b [Pa] of the facets between ``inside`` (bool per body) and the
    rest when the rest moves away from it rigidly along ±x1 (monotonic, so each δ is evaluated
    from the virgin state)."""
    import dataclasses

    a, b = inside[meso.facet_bodies[:, 0]], inside[meso.facet_bodies[:, 1]]
    cut = np.flatnonzero(a != b)
    away = np.where(a[cut], 1.0, -1.0)  # the outside body moves by +δ e1 relative to inside
    # ... on the x1 = 0 side; the caller flips x1 for the other face
    d = meso.facet_frame[cut][:, :, 0] * away[:, None]  # R e1 per cut facet
    k, n = cut.size, deltas.size
    sub = dataclasses.replace(law, **{f: np.tile(getattr(law, f)[cut], n)
                                      for f in ("lengths", "h", "ft", "Kt", "Ks", "n_t")})
    strain = (deltas[:, None, None] * d[None] / meso.facet_length[cut][None, :, None]).reshape(-1, 3)
    t, _ = sub.evaluate(strain, sub.initial_state())
    force = np.einsum("dkj,dkj->dk", t.reshape(n, k, 3), np.broadcast_to(d, (n, k, 3)))
    force = force @ meso.facet_area[cut]
    return float(force.max()) / (meso.size[1] * meso.size[2])


def mechanism(variants, sizes, seeds) -> dict:
    from ratescale.discrete.realization import build_realization
    from ratescale.discrete.simulate import gripped_bodies

    out = {}
    l_min = 6e-6
    for variant in variants:
        opts, geo = VARIANTS[variant]
        grip, bodies = opts.get("grip", "clamped"), opts["grip_bodies"]
        for size in sizes:
            acc = {k: [] for k in ("layer_n1", "layer_phi", "bulk_n1", "bulk_phi", "cut_near",
                                   "cut_bulk", "hole_area", "shallow_depth", "modulus", "layer_n",
                                   "bulk_n", "onset_depth", "onset_depth_field")}
            for seed in seeds:
                meso, law, _ = build_realization(size=size * 1e-6, seed=seed, uniform_field=True,
                                                 **geo)
                D = float(meso.size[0])
                eps = 1e-4
                strain, reaction = static_state(meso, law, grip, bodies, eps)
                acc["modulus"].append(reaction / eps)
                phi = stress_index(law, strain)
                lo, hi = gripped_bodies(meso, bodies)
                held = np.zeros(meso.n_bodies, bool)
                held[lo] = held[hi] = True
                nheld = held[meso.facet_bodies].sum(axis=1)
                c1 = meso.facet_centroid[:, 0]
                layer = nheld == 1
                bulk = (np.minimum(c1, D - c1) > 2 * l_min) & (nheld == 0)
                n1 = np.abs(meso.facet_frame[:, 0, 0])
                # where damage starts: the facet that reaches its elastic limit first, with h = 1
                # and with the random field (same nuclei: the field is drawn after them)
                depth_f = np.minimum(c1, D - c1)
                acc["onset_depth"].append(float(depth_f[np.argmax(phi)]))
                _, law_field, _ = build_realization(size=size * 1e-6, seed=seed, **geo)
                acc["onset_depth_field"].append(
                    float(depth_f[np.argmax(stress_index(law_field, strain))]))
                for name, sel in (("layer", layer), ("bulk", bulk)):
                    acc[name + "_n1"].append(n1[sel])
                    acc[name + "_phi"].append(phi[sel])
                    acc[name + "_n"].append(int(sel.sum()))
                deltas = np.linspace(0.05, 6.0, 120) * float(law.ft.mean()) / law.E0 * l_min
                x1 = meso.nuclei[:, 0]
                near, far = [], []
                for side, grip_set, depth in ((0, lo, x1), (1, hi, D - x1)):
                    for c in np.arange(0.25e-6, D / 2, 0.25e-6):
                        inside = depth < c
                        inside[grip_set] = True
                        if side == 1:  # the far face: mirror so that "outside" moves by +δ
                            inside = ~inside
                        sigma = cut_strength(meso, law, inside, deltas)
                        if c <= l_min:
                            near.append(sigma)
                        elif c >= 2 * l_min:
                            far.append(sigma)
                acc["cut_near"].append(min(near))
                acc["cut_bulk"].append(min(far))
                cells = meso.cells
                for k, name in ((0, "x1_min"), (1, "x1_max")):
                    polys = np.flatnonzero(cells["face_boundary"] == k)
                    owner = cells["face_cells"][polys, 0]
                    a = np.array([_polygon_area(cells, p) for p in polys])
                    grip_set = lo if k == 0 else hi
                    acc["hole_area"].append(float(a[~np.isin(owner, grip_set)].sum() / a.sum()))
                inner = np.setdiff1d(np.arange(meso.n_bodies), np.concatenate([lo, hi]))
                acc["shallow_depth"].append(float(np.min(np.minimum(x1[inner], D - x1[inner]))))
            layer_phi = np.concatenate(acc["layer_phi"])
            bulk_phi = np.concatenate(acc["bulk_phi"])
            row = dict(
                seeds=len(seeds), reaction_modulus_pa=float(np.mean(acc["modulus"])),
                layer_facets_per_specimen=float(np.mean(acc["layer_n"])),
                layer_n1_mean=float(np.concatenate(acc["layer_n1"]).mean()),
                bulk_n1_mean=float(np.concatenate(acc["bulk_n1"]).mean()),
                layer_phi_mean=float(layer_phi.mean()), bulk_phi_mean=float(bulk_phi.mean()),
                layer_phi_p90=float(np.quantile(layer_phi, 0.9)),
                bulk_phi_p90=float(np.quantile(bulk_phi, 0.9)),
                layer_phi_p99=float(np.quantile(layer_phi, 0.99)),
                bulk_phi_p99=float(np.quantile(bulk_phi, 0.99)),
                cut_near_grip_pa=float(np.mean(acc["cut_near"])),
                cut_bulk_pa=float(np.mean(acc["cut_bulk"])),
                cut_ratio_per_seed=[a / b for a, b in zip(acc["cut_near"], acc["cut_bulk"])],
                ungripped_face_area=float(np.mean(acc["hole_area"])),
                shallowest_inner_nucleus_m=float(np.mean(acc["shallow_depth"])),
                onset_depths_m=acc["onset_depth"], onset_depths_field_m=acc["onset_depth_field"])
            out.setdefault(variant, {})[f"{size:g}"] = row
            print(f"{variant:8s} {size:4.0f} µm: reaction modulus {row['reaction_modulus_pa'] / 1e9:5.1f}"
                  f" GPa; first "
                  f"layer |n1| {row['layer_n1_mean']:.3f} (bulk {row['bulk_n1_mean']:.3f}), φ mean "
                  f"{row['layer_phi_mean']:.3f} p90 {row['layer_phi_p90']:.3f} p99 "
                  f"{row['layer_phi_p99']:.3f} (bulk {row['bulk_phi_mean']:.3f} / "
                  f"{row['bulk_phi_p90']:.3f} / {row['bulk_phi_p99']:.3f}); weakest cut near a "
                  f"grip {row['cut_near_grip_pa'] / 1e6:.1f} MPa, in the bulk "
                  f"{row['cut_bulk_pa'] / 1e6:.1f} MPa; ungripped share of the loaded faces "
                  f"{row['ungripped_face_area']:.1%}; shallowest inner nucleus "
                  f"{row['shallowest_inner_nucleus_m'] * 1e6:.2f} µm; first damage within l_min "
                  f"of a loaded face in {np.sum(np.array(acc['onset_depth']) < l_min)} (h = 1) and "
                  f"{np.sum(np.array(acc['onset_depth_field']) < l_min)} (field) of {len(seeds)}",
                  flush=True)
    return out


def _paired(sections: dict) -> None:
    """Paired differences against ``clamped`` where the realization is the same (same nuclei)."""
    for tag, section in sections.items():
        base = sections.get(tag.replace(section["variant"], "clamped", 1))
        if base is None or section["variant"] in ("clamped", "bare"):
            continue
        ref = {(r["size_um"], r["seed"], r["rate"]): r["sigma_n_pa"] for r in base["runs"]}
        paired = []
        for size in sorted({r["size_um"] for r in section["runs"]}):
            d = [r["sigma_n_pa"] / ref[(size, r["seed"], r["rate"])] - 1 for r in section["runs"]
                 if r["size_um"] == size and (size, r["seed"], r["rate"]) in ref]
            if d:
                m, h = mean_ci(d)
                paired.append(dict(size_um=size, pairs=len(d), mean_relative_difference=m,
                                   ci95=h, min=float(np.min(d)), max=float(np.max(d))))
        section["paired_vs_clamped"] = paired
        section["slope_difference_vs_clamped"] = _paired_slopes(section["runs"], base["runs"])


def _paired_slopes(runs: list[dict], base: list[dict], draws: int = 4000) -> list[dict]:
    """Size-effect slope of a treatment minus that of ``clamped`` between consecutive sizes,
    from the ratio of the mean σ_N on the seeds run at both sizes under both, with a 95 %
    bootstrap interval over those seeds (``default_rng(0)``)."""
    this = {(r["size_um"], r["seed"]): r["sigma_n_pa"] for r in runs}
    ref = {(r["size_um"], r["seed"]): r["sigma_n_pa"] for r in base}
    sizes = sorted({k[0] for k in this})
    rng = np.random.default_rng(0)
    out = []
    for a, b in zip(sizes, sizes[1:]):
        seeds = np.array(sorted({k[1] for k in this if all((z, k[1]) in this and (z, k[1]) in ref
                                                           for z in (a, b))}))
        if seeds.size < 2:
            continue

        def slope(idx):
            ratio = [np.mean([this[(z, s)] for s in idx]) / np.mean([ref[(z, s)] for s in idx])
                     for z in (a, b)]
            return float(np.log(ratio[1] / ratio[0]) / np.log(b / a))

        boot = [slope(rng.choice(seeds, seeds.size)) for _ in range(draws)]
        out.append(dict(sizes_um=[a, b], seeds=int(seeds.size), difference=slope(seeds),
                        ci95=[float(np.quantile(boot, 0.025)), float(np.quantile(boot, 0.975))]))
    return out


def _polygon_area(cells, p: int) -> float:
    v = cells["vertices"][cells["face_vertices"][cells["face_offsets"][p]:cells["face_offsets"][p + 1]]]
    return 0.5 * float(np.linalg.norm(np.sum(np.cross(v, np.roll(v, -1, axis=0)), axis=0)))


def moduli(thicknesses_um, size_um: float, seeds) -> dict:
    """Static nominal modulus (clamped grips, h = 1) of D × D × b specimens against b, and the
    uniform-strain bound E0 (2 + 3α)/(4 + α) of the facet law."""
    from ratescale.discrete.material import default_material
    from ratescale.discrete.realization import build_realization

    mat = default_material()
    rows = []
    for b in thicknesses_um:
        values = []
        for seed in seeds:
            meso, law, _ = build_realization(size=(size_um * 1e-6, size_um * 1e-6, b * 1e-6),
                                             seed=seed, uniform_field=True)
            values.append(static_state(meso, law, "clamped", "nuclei", 1e-4)[1] / 1e-4)
        rows.append(dict(thickness_um=b, size_um=size_um, bodies=meso.n_bodies,
                         modulus_pa=values, modulus_mean_pa=float(np.mean(values))))
        print(f"b = {b:g} µm ({meso.n_bodies} bodies): nominal E {np.mean(values) / 1e9:.1f} GPa "
              f"({', '.join(f'{v / 1e9:.1f}' for v in values)})", flush=True)
    bound = mat.E0 * (2 + 3 * mat.alpha) / (4 + mat.alpha)
    print(f"uniform-strain bound E0 (2 + 3α)/(4 + α) = {bound / 1e9:.1f} GPa")
    return {**provenance(), "rows": rows, "uniform_strain_bound_pa": bound}


def _stored() -> dict:
    """The stored results without the file's own provenance (``save`` writes the new one; each
    section keeps the command, date and machine that produced it)."""
    try:
        stored = json.loads((RESULTS / "validate_boundary.json").read_text())
    except (OSError, ValueError):
        return {}
    return {k: v for k, v in stored.items() if k not in ("command", "date", "machine")}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--variants", default="clamped,cells,bare",
                    help=f"comma-separated, of {', '.join(VARIANTS)}")
    ap.add_argument("--sizes", default="50,100", help="D in µm, comma-separated")
    ap.add_argument("--seeds", type=int, default=20, help="seeds first .. first + n - 1")
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--rate", type=float, default=1.0, help="strain rate [1/s]")
    ap.add_argument("--uniform-field", action="store_true", help="h = 1 on every facet")
    ap.add_argument("--b", type=float, default=10.0,
                    help="thickness b in µm of the simulated specimens (tag suffix -b<b> if not 10)")
    ap.add_argument("--mechanism", action="store_true",
                    help="measure the layer at the grips (static, h = 1) instead of simulating")
    ap.add_argument("--thickness", default=None,
                    help="b in µm, comma-separated: static modulus against the thickness "
                         "(D = the first of --sizes) instead of simulating")
    ap.add_argument("--summarize", action="store_true",
                    help="only recompute the summaries of the stored runs and print them")
    args = ap.parse_args()
    variants = args.variants.split(",")
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        ap.error(f"unknown variants {unknown}; allowed {', '.join(VARIANTS)}")
    sizes = [float(x) for x in args.sizes.split(",")]
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    if args.thickness:
        found = moduli([float(b) for b in args.thickness.split(",")], sizes[0], seeds)
        stored = _stored()
        save("validate_boundary", {**stored, "moduli": found})
        return
    if args.mechanism:
        rows = mechanism(variants, sizes, seeds)
        stored = _stored()
        found = stored.get("mechanism", {})
        for variant, by_size in rows.items():
            found[variant] = {**provenance(), "sizes": by_size}
        save("validate_boundary", {**stored, "mechanism": found})
        return
    sections = _stored().get("sections", {})
    computed = []
    if args.summarize:
        for tag, section in sections.items():
            runs = section["runs"]
            section["cells"] = [cell_summary([r for r in runs if r["size_um"] == size], size)
                                for size in sorted({r["size_um"] for r in runs})]
            section["size_effect"] = slopes(section["cells"])
            section["first_layer_all_sizes"] = pooled_first_layer(section["cells"])
        computed, variants = list(sections), []
    for variant in variants:
        tag = (variant + ("-h1" if args.uniform_field else "")
               + (f"-b{args.b:g}" if args.b != 10.0 else ""))
        section = sections.get(tag, {"runs": []})
        keep = [r for r in section["runs"]
                if not (r["size_um"] in sizes and r["seed"] in seeds and r["rate"] == args.rate)]
        new = []
        for size in sizes:
            for seed in seeds:
                r = run_one(variant, size, seed, args.uniform_field, args.rate, args.b)
                r["rate"] = args.rate
                new.append(r)
                print(f"{tag:10s} {size:4.0f} µm seed {seed:2d}: σ_N {r['sigma_n_pa'] / 1e6:6.1f} "
                      f"MPa (Eq. 24 {r['sigma_eq24_pa'] / 1e6:6.1f}), E {r['modulus_pa'] / 1e9:5.1f}"
                      f" GPa, crack at x1/D = {r['crack_position']:.3f}, {r['cpu_s']:.1f} s",
                      flush=True)
        runs = sorted(keep + new, key=lambda r: (r["rate"], r["size_um"], r["seed"]))
        cells = [cell_summary([r for r in runs if r["size_um"] == size and r["rate"] == args.rate],
                              size)
                 for size in sorted({r["size_um"] for r in runs if r["rate"] == args.rate})]
        computed.append(tag)
        sections[tag] = {**provenance(), "variant": variant, "uniform_field": args.uniform_field,
                         "thickness_um": args.b,
                         "rate": args.rate, "cells": cells, "size_effect": slopes(cells),
                         "first_layer_all_sizes": pooled_first_layer(cells), "runs": runs}
    stored = _stored()  # merge: another invocation may have saved meanwhile
    sections = {**stored.get("sections", {}), **{t: sections[t] for t in computed}}
    _paired(sections)
    save("validate_boundary", {**stored, "sections": sections})
    print("\n| treatment | D | runs | σ_N mean ± 95 % (MPa) | E (GPa) | outer tenth (95 % CI; p) "
          "| first layer (expected) |")
    print("|---|---|---|---|---|---|---|")
    for tag, section in sections.items():
        for c in section["cells"]:
            o, f = c["outer_tenth"], c["first_layer"]
            print(f"| {tag} | {c['size_um']:g} µm | {c['runs']} | {c['sigma_n_mean_pa'] / 1e6:.1f} ± "
                  f"{c['sigma_n_ci95_pa'] / 1e6:.1f} | {c['modulus_mean_pa'] / 1e9:.0f} | "
                  f"{o['count']}/{o['n']} ({o['ci95'][0]:.2f}–{o['ci95'][1]:.2f}; "
                  f"{o['p_value_greater']:.2g}) | {f['count']}/{f['n']} ({f['expected']:.1f}) |")
        pool = section["first_layer_all_sizes"]
        print(f"  {tag}: first layer, all sizes: {pool['count']}/{pool['n']} (expected "
              f"{pool['expected']:.1f}, p = {pool['p_value_greater']:.2g})")
        for s in section["size_effect"]:
            print(f"  {tag}: slope {s['sizes_um'][0]:g}→{s['sizes_um'][1]:g} µm: {s['slope']:+.3f}")
        for d in section.get("slope_difference_vs_clamped", []):
            print(f"  {tag}: slope minus clamped's, {d['sizes_um'][0]:g}→{d['sizes_um'][1]:g} µm "
                  f"({d['seeds']} seeds): {d['difference']:+.3f} ({d['ci95'][0]:+.3f} … "
                  f"{d['ci95'][1]:+.3f})")
        for p in section.get("paired_vs_clamped", []):
            print(f"  {tag}: paired vs clamped at {p['size_um']:g} µm: "
                  f"{p['mean_relative_difference']:+.1%} ± {p['ci95']:.1%} "
                  f"({p['min']:+.1%} … {p['max']:+.1%}, {p['pairs']} pairs)")


if __name__ == "__main__":
    main()

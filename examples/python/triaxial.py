"""A small triaxial test from Python: the experiment as a dict, the run, the curves.

    pip install ./crates/sandpack-py matplotlib   # or: maturin develop -m crates/sandpack-py/Cargo.toml
    python examples/python/triaxial.py [results-folder]

About 1,500 grains of Medium Ottawa sand in a 3.5 mm × 5.25 mm cylinder, linear contacts,
50 psi confining pressure, sheared to 5 % axial strain with the permeability of every
snapshot; about a minute on two cores. The platens have the thesis's friction (0.25): on a
specimen this squat (height 1.5 diameters, 8 grains across) they restrain its ends, so the
grains inside carry about twice the confining pressure sideways (history.csv's
sigma_xx_interior) and q reaches about 10 σ3; with "wall_friction": 0.0 the peak falls by a
fifth (BENCHMARKS.md §12). The deviatoric stress, the volumetric strain and
K/K0 are plotted to triaxial.png when matplotlib is installed, and printed otherwise.
"""

import sys

import numpy as np

import sandpack

EXPERIMENT = {
    "name": "python-triaxial",
    "procedure": "triaxial",
    "specimen": {
        "geometry": {"shape": "cylinder", "diameter": "3.5 mm", "height": "5.25 mm"},
        "porosity": 0.40,
        "distribution": "medium-ottawa",
        "seed": 5,
        "floaters": {"min_contacts": 4, "gap": "20 %"},
    },
    "material": {
        "contact": "linear",
        "kn": "1 MN/m",
        "ks": "1 MN/m",
        "density": "2650 kg/m3",
        "friction": 0.75,
        "wall_friction": 0.25,
        "local_damping": 0.7,
    },
    "rolling": {"crf": 10},
    "consolidation": {
        "confining": "50 psi",
        "increment": "20 kPa",
        "increment_steps": 500,
        "tolerance": "5 %",
        "unbalanced_force": 0.02,
    },
    "shear": {"rate": "0.1 m/s", "axial_strain": "5 %"},
    "output": {"history_interval": 200, "snapshot_strains": ["2.5 %", "5 %"]},
    "permeability": {"control_radius": 6},
}


def main(out):
    res = sandpack.run(EXPERIMENT, out=out, force=True)
    h = res.history
    if not isinstance(h, np.ndarray):  # a pandas DataFrame
        h = h.to_records(index=False)
    shear = h[h["stage"] != "consolidation"]
    s = res.summary
    print(
        f"{s['particles']} grains: peak q = {s['peak_deviatoric_pa'] / 1e3:.1f} kPa at "
        f"εa = {100 * s['axial_strain_at_peak']:.2f} %, max dilation εv = {100 * s['max_dilation']:+.3f} %"
    )
    # The flux tensor is the headline (docs/permeability-uncertainty.md): its K/K0 as the
    # mean and 95 % interval over the control spheres; the thesis's ellipsoid beside it.
    for p in s["permeability"]:
        u = (p.get("uncertainty") or {}).get("tensor_ratio")
        if u:
            tensor = " ".join(f"{m:.3f} [{lo:.3f}, {hi:.3f}]" for m, (lo, hi) in zip(u["mean"], u["ci95"]))
        else:
            tensor = " ".join(f"{k:.3f}" for k in p["tensor_k_over_k0"])
        print(f"  {p['label']:>16}: tensor K/K0 = {tensor}   ellipsoid K/K0 = " + " ".join(f"{k:.3f}" for k in p["k_over_k0"]))
    for label, pack in res.snapshots.items():
        print(f"  snapshot {label}: {len(pack)} spheres, solid volume {pack.solid_volume():.4e} m³")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        for r in shear[:: max(1, len(shear) // 10)]:
            print(f"  εa {100 * r['axial_strain']:6.2f} %   q {r['deviatoric_stress'] / 1e3:8.2f} kPa   εv {100 * r['volumetric_strain']:+.3f} %")
        return
    fig, ax = plt.subplots(1, 3, figsize=(13, 4))
    ax[0].plot(100 * shear["axial_strain"], shear["deviatoric_stress"] / 1e3)
    ax[0].set(xlabel="axial strain [%]", ylabel="q [kPa]", title="Deviatoric stress")
    ax[1].plot(100 * shear["axial_strain"], 100 * shear["volumetric_strain"])
    ax[1].set(xlabel="axial strain [%]", ylabel="εv [%] (compression +)", title="Volumetric strain")
    perm = s["permeability"]
    if perm:
        e = [100 * p["axial_strain"] for p in perm]
        for k in range(3):
            mean, err = [], [[], []]
            for p in perm:
                u = (p.get("uncertainty") or {}).get("tensor_ratio")
                m = u["mean"][k] if u else p["tensor_k_over_k0"][k]
                lo, hi = u["ci95"][k] if u else (m, m)
                mean.append(m)
                err[0].append(m - lo)
                err[1].append(hi - m)
            ax[2].errorbar(e, mean, yerr=err, fmt="o-", capsize=3, label=f"tensor k{k + 1}/K0")
            ax[2].plot(e, [p["k_over_k0"][k] for p in perm], ":", color="grey")
        ax[2].set(xlabel="axial strain [%]", ylabel="K / K0", title="Principal permeabilities")
        ax[2].legend()
    fig.tight_layout()
    fig.savefig("triaxial.png", dpi=120)
    print("figure: triaxial.png")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "python-triaxial")

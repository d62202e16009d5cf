"""Permeability, experiment runs and results folders from Python."""

import copy

import numpy as np
import pytest

import sandpack

TINY = {
    "name": "tiny",
    "procedure": "triaxial",
    "specimen": {
        "geometry": {"shape": "cylinder", "diameter": "2.5 mm", "height": "3.75 mm"},
        "porosity": 0.40,
        "distribution": "medium-ottawa",
        "seed": 3,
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
    "consolidation": {
        "confining": "50 psi",
        "increment": "50 kPa",
        "increment_steps": 200,
        "tolerance": "5 %",
        "unbalanced_force": 0.05,
    },
    "shear": {"rate": "0.1 m/s", "axial_strain": "1 %"},
    "output": {"history_interval": 100, "snapshot_strains": ["0.5 %", "1 %"]},
    "permeability": {"enabled": False},
}


def cubic(n, spacing=1e-3, r=0.4e-3, jitter=0.0, seed=7):
    """n³ spheres on a simple cubic lattice, each centre moved by up to ±jitter per axis
    (an irregular pore network without overlaps while 2 jitter < spacing − 2 r)."""
    g = np.arange(n) * spacing
    x, y, z = (a.ravel() for a in np.meshgrid(g, g, g, indexing="ij"))
    if jitter:
        rng = np.random.default_rng(seed)
        x, y, z = (a + rng.uniform(-jitter, jitter, a.size) for a in (x, y, z))
    return sandpack.Pack(x, y, z, np.full(n**3, r))


CENTRE = [5.5e-3] * 3  # the middle of cubic(12)
RADIUS = 4.5e-3


@pytest.fixture(scope="module")
def lattice_perm():
    p = cubic(12, jitter=0.05e-3)
    return p, sandpack.permeability(p, centre=CENTRE, radius=RADIUS, spheres="none")


def test_permeability_of_a_cubic_lattice_is_isotropic(lattice_perm):
    _, k = lattice_perm
    t = np.asarray(k["tensor"]["principal_m2"])
    assert t.shape == (3,)
    assert np.all(t > 0)
    # A simple cubic lattice: the tensor is isotropic up to the discretisation of the
    # control sphere's regions.
    assert (t.max() - t.min()) / t.mean() < 0.1
    table = k["directions_table"]
    assert table["k_m2"].shape == (len(k["directions"]),)
    assert np.all(table["k_m2"] > 0)
    assert k["headline"] == "tensor"
    assert k["uncertainty"] is None


def test_permeability_scales_with_length_squared(lattice_perm):
    p, k = lattice_perm
    big = p.scaled(2.0)
    k2 = sandpack.permeability(big, centre=[2 * c for c in CENTRE], radius=2 * RADIUS, spheres="none")
    np.testing.assert_allclose(k2["directions_table"]["k_m2"], 4 * k["directions_table"]["k_m2"], rtol=1e-6)
    np.testing.assert_allclose(k2["tensor"]["principal_m2"], 4 * np.asarray(k["tensor"]["principal_m2"]), rtol=1e-6)


def test_permeability_against_itself_as_reference_is_one_with_an_interval():
    """K/K0 of a pack against itself is 1 in every direction, and the uncertainty over the
    control spheres is reported with intervals that contain it."""
    q = cubic(12, jitter=0.05e-3, seed=3)
    k = sandpack.permeability(q, centre=CENTRE, radius=RADIUS, reference=q, spheres="centre", bootstrap=50)
    np.testing.assert_allclose(k["ellipsoid"]["k_ratio"], 1.0, rtol=1e-6)
    u = k["uncertainty"]
    assert u is not None and u["k0"] == "per-direction"
    assert len(u["spheres"]) == 1
    ci = np.asarray(u["ellipsoid_ratio"]["ci95"])
    assert ci.shape == (3, 2)
    assert np.all(ci[:, 0] <= 1.0 + 1e-9) and np.all(ci[:, 1] >= 1.0 - 1e-9)
    t = np.asarray(u["tensor_m2"]["ci95"])
    assert t.shape == (3, 2) and np.all(t[:, 0] > 0) and np.all(t[:, 0] <= t[:, 1])


def test_permeability_errors():
    with pytest.raises(sandpack.SandpackError, match="throat rule 'wide' is not known"):
        sandpack.permeability(cubic(3), throat="wide")
    with pytest.raises(sandpack.SandpackError, match="permeability of the pack"):
        sandpack.permeability(cubic(3), spheres="none")
    with pytest.raises(ValueError, match="at least 3 of the pack's largest radii"):
        sandpack.permeability(cubic(10), radius=1e-3)  # 3 r_max = 1.2 mm
    with pytest.raises(TypeError, match="reference: expected a Pack"):
        sandpack.permeability(cubic(10), reference=1e-10)
    for bad in (0.0, 0.5):
        with pytest.raises((ValueError, sandpack.SandpackError), match="offset_tolerance"):
            sandpack.permeability(cubic(12, jitter=0.05e-3), centre=CENTRE, radius=RADIUS, offset_tolerance=bad)


def test_run_a_dict_and_load_the_results(tmp_path):
    out = tmp_path / "tiny"
    res = sandpack.run(TINY, out=str(out), permeability=False)
    h = res.history if isinstance(res.history, np.ndarray) else res.history.to_records(index=False)
    assert "axial_strain" in h.dtype.names and "deviatoric_stress" in h.dtype.names
    assert h["axial_strain"][-1] == pytest.approx(0.01, abs=2e-3)
    assert res.summary["procedure"] == "triaxial"
    assert res.summary["particles"] > 100
    assert list(res.snapshots)[0] == "consolidated"
    snap = res.snapshots["consolidated"]
    assert isinstance(snap, sandpack.Pack) and len(snap) == res.summary["particles"]
    np_hist = sandpack.load_results(out, pandas=False).history
    assert isinstance(np_hist, np.ndarray)
    np.testing.assert_array_equal(np_hist["step"], h["step"])

    # The consolidated pack, exported as a LAMMPS dump, starts a new experiment.
    dump = tmp_path / "consolidated.dump"
    sandpack.write_pack(snap, str(dump))
    again = copy.deepcopy(TINY)
    spec = again["specimen"]
    del spec["porosity"], spec["distribution"]
    spec["pack"] = str(dump)
    # The membrane let the consolidated specimen bulge a little past its nominal diameter.
    spec["geometry"]["diameter"] = "2.6 mm"
    again["shear"]["axial_strain"] = "0.5 %"
    again["output"]["snapshot_strains"] = ["0.5 %"]
    res2 = sandpack.run(again, out=str(tmp_path / "imported"), permeability=False)
    assert res2.summary["particles"] == len(snap)
    assert res2.summary["peak_deviatoric_pa"] > 0

    # Errors name the key; nothing is created for a refused experiment.
    bad = copy.deepcopy(again)
    bad["specimen"]["geometry"]["diameter"] = "1.5 mm"
    with pytest.raises(sandpack.SandpackError, match="overlaps the cylinder|centre outside the cylinder"):
        sandpack.run(bad, out=str(tmp_path / "refused"))
    assert not (tmp_path / "refused").exists()
    with pytest.raises(sandpack.SandpackError, match="the folder is not empty .* pass --force"):
        sandpack.run(TINY, out=str(out))
    with pytest.raises(sandpack.SandpackError, match="None is not allowed|experiment dict"):
        sandpack.run({"name": None}, out=str(tmp_path / "x"))


def test_load_results_of_a_folder_that_is_not_one(tmp_path):
    with pytest.raises(sandpack.SandpackError, match="no history.csv"):
        sandpack.load_results(tmp_path)


def test_run_a_file_and_read_the_history_as_a_dataframe(tmp_path):
    """An experiment file on disk (as `sandpack run FILE`), its relative pack path taken from
    the file's folder; the history as a pandas DataFrame when pandas is there."""
    pd = pytest.importorskip("pandas")
    # A pack sandpack made, moved next to an experiment file that names it relatively.
    made = sandpack.run(TINY | {"shear": {"rate": "0.1 m/s", "axial_strain": "0.2 %"}, "output": {"history_interval": 20}},
                        out=str(tmp_path / "made"), permeability=False)
    folder = tmp_path / "study"
    folder.mkdir()
    sandpack.write_pack(made.snapshots["consolidated"], str(folder / "start.csv"))
    exp = folder / "from-pack.toml"
    exp.write_text(
        """name = "from-pack"
procedure = "triaxial"
[specimen]
geometry = { shape = "cylinder", diameter = "2.6 mm", height = "3.75 mm" }
pack = "start.csv"
[material]
contact = "linear"
kn = "1 MN/m"
ks = "1 MN/m"
density = "2650 kg/m3"
friction = 0.75
wall_friction = 0.25
local_damping = 0.7
[consolidation]
confining = "50 psi"
increment = "50 kPa"
increment_steps = 200
tolerance = "5 %"
unbalanced_force = 0.05
[shear]
rate = "10 /s"
axial_strain = "0.3 %"
[output]
history_interval = 20
[permeability]
enabled = false
"""
    )
    res = sandpack.run(str(exp), out=str(tmp_path / "res"))
    assert isinstance(res.history, pd.DataFrame)
    assert {"stage", "axial_strain", "volumetric_strain", "deviatoric_stress"} <= set(res.history.columns)
    assert res.history["axial_strain"].iloc[-1] >= 0.003 - 1e-9
    assert res.summary["particles"] == len(made.snapshots["consolidated"])
    arr = sandpack.load_results(tmp_path / "res", pandas=False).history
    np.testing.assert_array_equal(arr["deviatoric_stress"], res.history["deviatoric_stress"].to_numpy())

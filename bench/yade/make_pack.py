# The shared pack of the sandpack-vs-YADE check (BENCHMARKS.md), made by YADE: 2,000
# spheres (radius 1.45 mm ± 20 % placed loosely, grown to about 2 mm) in a cuboid, compacted by radius growth without
# friction, then equilibrated at 50 psi on six frictionless servo walls with the check's
# contact model (full Hertz–Mindlin, G = 30 GPa, nu = 0.064, grain friction 0.3, Cundall
# damping 0.7, no gravity). Writes the pack (`x y z r`, metres, sandpack axes: z up) and
# its walls (`box xlo ylo zlo xhi yhi zhi`) for sandpack's `[specimen] pack` / `walls`.
# Not run by CI:
#
#   nice -n 10 yade -n -j 1 -x make_pack.py PACK.txt WALLS.txt
import math
import sys

from yade import pack, utils

pack_out, walls_out = sys.argv[1], sys.argv[2]
G, NU, RHO = 30e9, 0.064, 2650.0
E = 2.0 * G * (1.0 + NU)
SIGMA = 50 * 6894.757293168361

O.materials.append(FrictMat(young=E, poisson=NU, frictionAngle=0.0, density=RHO, label="grains"))
O.materials.append(FrictMat(young=E, poisson=NU, frictionAngle=0.0, density=0.0, label="walls"))
mn, mx = Vector3(0, 0, 0), Vector3(0.045, 0.058, 0.045)  # YADE's y is the vertical axis
walls = utils.aabbWalls([mn, mx], thickness=0, material="walls")
wall_ids = O.bodies.append(walls)
sp = pack.SpherePack()
sp.makeCloud(mn, mx, rMean=1.45e-3, rRelFuzz=0.2, num=2000, seed=11)
sp.toSimulation(material="grains")
print(f"{len(sp)} spheres placed")

triax = TriaxialStressController(
    maxMultiplier=1.0 + 5e-4,  # radius growth per stress update while far from the target
    finalMaxMultiplier=1.0 + 1e-6,
    thickness=0,
    stressMask=7,
    internalCompaction=True,
    goal1=-SIGMA,
    goal2=-SIGMA,
    goal3=-SIGMA,
)
O.engines = [
    ForceResetter(),
    InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Box_Aabb()]),
    InteractionLoop(
        [Ig2_Sphere_Sphere_ScGeom(), Ig2_Box_Sphere_ScGeom()],
        [Ip2_FrictMat_FrictMat_MindlinPhys()],
        [Law2_ScGeom_MindlinPhys_Mindlin()],
    ),
    triax,
    NewtonIntegrator(damping=0.7, gravity=(0, 0, 0)),
]
O.dt = 0.5 * utils.PWaveTimeStep()


# Loose criteria: the pack only has to be near 50 psi and near equilibrium; both programs
# then consolidate it on their own servo walls to 1 % of 50 psi and an unbalanced force
# below 0.01 with the test's friction before they shear it.
def settled():
    return utils.unbalancedForce() < 0.05 and abs(-triax.meanStress - SIGMA) / SIGMA < 0.02


# A frictionless pack grown by radius expansion keeps an unbalanced force of 0.2-0.3 for
# tens of thousands of steps once near the target stress (every growth step disturbs it);
# after GROWTH_STEPS the growth ends as soon as the stress is right, and the frictional
# stage below settles it.
GROWTH_STEPS = 30000


def stress_reached():
    return abs(-triax.meanStress - SIGMA) / SIGMA < 0.02


while True:
    O.run(1000, True)
    print(f"growth: step {O.iter}, mean stress {-triax.meanStress:.4e} Pa, unbalanced {utils.unbalancedForce():.3f}")
    if settled() or (O.iter >= GROWTH_STEPS and stress_reached()) or O.iter > 300000:
        break
# Friction 0.3 between grains, then the walls alone bring the pack back to 50 psi.
triax.internalCompaction = False
utils.setContactFriction(math.atan(0.3))
O.materials[0].frictionAngle = math.atan(0.3)
O.dt = 0.7 * utils.PWaveTimeStep()
while True:
    O.run(1000, True)
    print(f"friction 0.3: step {O.iter}, mean stress {-triax.meanStress:.4e} Pa, unbalanced {utils.unbalancedForce():.3f}")
    if settled() or O.iter > 600000:
        break
b = [O.bodies[i].state.pos for i in wall_ids]
solid = sum(4.0 / 3.0 * math.pi * x.shape.radius**3 for x in O.bodies if isinstance(x.shape, Sphere))
box = (b[1][0] - b[0][0]) * (b[3][1] - b[2][1]) * (b[5][2] - b[4][2])
print(f"equilibrated at step {O.iter}: mean stress {-triax.meanStress:.4e} Pa, porosity {1 - solid / box:.4f}")

lo = (b[0][0], b[4][2], b[2][1])  # sandpack (x, y, z) = YADE (x, z, y)
hi = (b[1][0], b[5][2], b[3][1])
with open(walls_out, "w") as f:
    f.write("# walls of the YADE pack equilibrated at 50 psi, metres (sandpack axes, z up)\n")
    f.write("box " + " ".join(f"{v:.17e}" for v in (*lo, *hi)) + "\n")
with open(pack_out, "w") as f:
    f.write("# YADE pack equilibrated at 50 psi, metres (sandpack axes, z up)\n# x y z r\n")
    for body in O.bodies:
        if isinstance(body.shape, Sphere):
            p = body.state.pos
            f.write(f"{p[0]:.17e} {p[2]:.17e} {p[1]:.17e} {body.shape.radius:.17e}\n")

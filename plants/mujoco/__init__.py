"""MuJoCo plant: the beam as a hinge chain of rigid segments on a prescribed-speed hub.

Discretisation (rigid-finite-element split): N equal divisions of length l = L/N; a torsional
spring k = EI/l sits at the middle of each division, x_j = (j + 1/2) l, and the rigid bodies run
from spring to spring, so a half division stays welded to the hub (it is left out: a prescribed
hub makes it inert) and the last body is a half division ending at the tip. Each body carries
its share of rho*A: mass rho*A*len, centre at its middle, I_zz = m len^2/12 (Euler-Bernoulli, no
section rotary inertia, as the FE model). This split converges as O(1/N^2), from above; a
spring at the start of every division would carry a whole division of root compliance and
converge only as O(1/N). For in-plane (lead-lag) bending all hinges turn about the spin axis z;
for beam.plane == "flapwise" about the hub-frame -y axis. The segments are axially rigid
(inextensible: no Coriolis coupling at linear order).

Hub: a hinge about z with huge damping C_HUB and armature J_HUB, driven by the torque
C_HUB * Omega(t) + J * dOmega/dt: a flywheel whose speed loop (time constant J_HUB / C_HUB =
10 ms, C_HUB h / J_HUB ~ 1e-3, stable explicit or implicit) holds the hub within 5e-8 rad/s of
Omega and adds < 1e-7 damping to mode 1 (a soft speed servo would damp it by percents). The beam
starts on the exact relative equilibrium: straight, hub at Omega(0), zero relative velocities.

Interface: one site actuator per actuator position with refsite on the hub and gear along the
hub-frame transverse axis (y in-plane, z flapwise: perpendicular to the undeformed beam in the
rotating frame), one framepos sensor per sensor position relative to the hub site; its
transverse component is the deflection.

Material damping (plants.damping, built from the chain's own prescribed-hub linearisation: joint
mass matrix M, tangent stiffness K, joint springs diag(k) as the material stiffness), relative
to the hub, so it acts in every physics step on the motion relative to the rotating frame:
``kelvin-voigt`` as joint damping c_j = beta k_j (implicit in Euler); ``modal`` and ``mass`` as the
full damping matrix D in MuJoCo's passive forces, qfrc_passive -= D qvel on the beam joints,
added at the end of mj_passive by a passive-force callback (mjcb_passive). This module installs
it around its own stepping, inverse-dynamics and mjd_transitionFD calls only (MuJoCo refuses to
compile any model while a Python callback is installed; these calls and compiles take turns
across threads, see _MUJOCO), and it acts inside them only: a mj_step called on the model from
outside the plant runs undamped. Explicit in Euler
(joint damping is implicit); the default step keeps the damped bound. It replaces one fixed
tendon per eigenvector of D, the same force to round-off: MuJoCo spends about 0.6 us per tendon
and step, so 24 tendons made the step 2.3 times the Kelvin-Voigt one at N = 24; the callback
costs about 4 us per step (benches/bench_damping.py measures both).
Without material damping there is none at all (no numerical damping either: symplectic Euler).

Linearisation (the protocol's): as integrated, MuJoCo's own one-step Jacobian (mjd_transitionFD)
composed over the substeps with the force held; as physics, the continuous prescribed-hub model
M q'' + (C + D) q' + K q = J^T F from central differences of MuJoCo's inverse dynamics.
"""

from plants.mujoco.analysis import chain_modes
from plants.mujoco.model import DEFAULT_INTEGRATOR, DEFAULT_SEGMENTS, INTEGRATORS, build
from plants.mujoco.plant import MuJoCoPlant, modes

__all__ = ["DEFAULT_INTEGRATOR", "DEFAULT_SEGMENTS", "INTEGRATORS", "MuJoCoPlant", "build", "chain_modes", "modes"]

"""The explicit time integration of the nodes: the leapfrog (central difference) of eq. 7,
v_{n+1/2} = v_{n-1/2} + dt F / m, x_{n+1} = x_n + dt v_{n+1/2}, for w and the in-plane u, v,
and the kinetic energies the ledger reads at t_n."""
import taichi as ti


@ti.func
def kinetic(m, vh, dv):
    """Kinetic energy at t_n of a mass m with leapfrog velocity vh = v_{n-1/2} and kick dv = dt F / m:
    with the synchronous velocity vh + dv/2, and the leapfrog's modified form m vh (vh + dv) / 2."""
    vs = vh + 0.5 * dv
    return ti.Vector([0.5 * m * vs * vs, 0.5 * m * vh * (vh + dv)])


@ti.func
def leapfrog(vel: ti.template(), pos: ti.template(), force: ti.template(), c, i, j, f, m, dt, rec, adv):
    """The leapfrog of one displacement of node (c, i, j) (w, or the in-plane u, v) under force f
    on mass m, with the run-time flags of a step: rec, the kinetic energies at t_n (see kinetic)
    and f into force (the diagnostics of the state); adv, v_{n+1/2} = v_{n-1/2} + dt f/m,
    x_{n+1} = x_n + dt v_{n+1/2}. (The start's half kick, Program._kick, uses the same dv.)
    One kick dv serves the diagnostics and the update: with fast math the compiler may otherwise
    round two forms of it differently, and a step would then depend on whether it records.
    Returns (kinetic energy, modified kinetic energy, velocity, displacement) after the pass."""
    dv = f * (dt / m)
    e = ti.Vector([0.0, 0.0])
    if rec:   # before the update: the energies of the state at t_n
        e = kinetic(m, vel[c, i, j], dv)
        force[c, i, j] = f
    vn = vel[c, i, j]
    xn = pos[c, i, j]
    if adv:
        vn += dv
        xn += dt * vn
        vel[c, i, j] = vn
        pos[c, i, j] = xn
    return ti.Vector([e[0], e[1], vn, xn])

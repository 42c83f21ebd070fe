"""The RAPRPM legs of every module (mirrors :class:`fishsim.raprpm.ModuleStack`:
``torque_and_stiffness`` in the lean law-of-cosines form of ``torque_and_leg_force``, and
``spring_energy``)."""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def module_torques(cos_q, sin_q, v, module_index, module_const, forces, module_out, rhs):
    """rhs[module joint] += tau - c qdot for every module at the joint angles' cos_q, sin_q (nv,); module_out (N, 6) = (tau, K_a, K_p, F_1,
    F_2, 0); returns the legs' spring energy for the actual forces held fixed, J.

    module_const (N, 2, 7) per leg: (p, q, r^2, k', k' |l_0|-term, rest length, damping) as
    ``ModuleStack._lean``; forces (N, 2) the actual internal forces, N."""
    spring = 0.0
    for j in range(module_index.shape[0]):
        iv = module_index[j]
        c, s = cos_q[iv], sin_q[iv]
        tau = 0.0
        k_act = 0.0
        k_pas = 0.0
        for leg in range(2):
            p = module_const[j, leg, 0]
            qc = module_const[j, leg, 1]
            k = module_const[j, leg, 3]
            length = math.sqrt(module_const[j, leg, 2] - 2.0 * (c * p - s * qc))
            force = forces[j, leg] + module_const[j, leg, 4] - k * length
            n_arm = s * p + c * qc  # (b x r)_z
            n_rate = c * p - s * qc  # b . r
            tau += force * n_arm / length
            arm = n_arm / length
            k_act -= force * (n_rate / length - n_arm * n_arm / (length * length * length))
            k_pas += arm * arm
            stretch = length - module_const[j, leg, 5]
            spring += 0.5 * k * stretch * stretch - forces[j, leg] * stretch
            module_out[j, 3 + leg] = force
        module_out[j, 0] = tau
        module_out[j, 1] = k_act
        module_out[j, 2] = module_const[j, 0, 3] * k_pas
        module_out[j, 5] = 0.0
        rhs[iv] += tau - module_const[j, 0, 6] * v[iv]
    return spring

"""Brush (Fiala-type) tire with combined slip: a structurally different tire for foreign plants.

The theoretical brush model of Pacejka, *Tire and Vehicle Dynamics*, 3rd ed. (2012), sec. 3.2.4
(combined slip, parabolic pressure distribution, isotropic bristles scaled per direction), as in
Fiala (1954) and Svendenius (2007, "Tire modeling and friction estimation", ch. 3):

* theoretical slips ``sx = k / (1 + k)``, ``sy = tan(a) / (1 + k)``;
* ``psi = sqrt((Kx sx)^2 + (Ky sy)^2)`` [N] with the slip stiffnesses ``Kx``, ``Ky`` [N];
* resultant force ``F = psi - psi^2 / (3 mu_p Fz) + psi^3 / (27 mu_p^2 Fz^2)`` while
  ``psi < 3 mu_p Fz``, else ``F = mu_p Fz`` (full sliding);
* components along the slip-stiffness vector: ``Fx = F Kx sx / psi``, ``Fy = F Ky sy / psi``.

The friction ``mu_p`` falls from the static value ``mu (pDx1 + pDx2 dfz)`` towards
``mu_slide_ratio`` times it as the theoretical slip grows,
``mu_p = mu_s (r + (1 - r) exp(-|s| / s_c))`` (a velocity-free form of the static/kinetic
friction of Svendenius 2007, eq. 3.31), so the force peaks and then falls like a measured tire.
The stiffnesses use the Magic Formula's load dependence (``Kx = Fz pKx1 exp(pKx3 dfz)``,
``Ky = pKy1 Fz0 sin(2 atan(Fz / (pKy2 Fz0)))``) so one coefficient set serves both models.

This is neither the estimator's Dugoff model (no ``lambda`` switch between an elastic and a
sliding regime on the combined slip) nor the simulator's Magic Formula.
"""

from __future__ import annotations

import math

from numba import njit

#: Smallest (1 + kappa) in the theoretical slips: a locked wheel slides at this value [-].
MIN_ROLLING = 0.02


@njit(cache=True, error_model="numpy")
def brush_forces(kappa, alpha, fz, mu, tp, lam_ky):
    """Combined-slip brush forces of one tire (compiled scalar kernel).

    Parameters
    ----------
    kappa : float
        Longitudinal slip ratio [-], positive when driving.
    alpha : float
        Slip angle [rad]; positive alpha gives positive (leftward) Fy.
    fz : float
        Vertical load [N]; no force for ``fz <= 0``.
    mu : float
        Road adhesion coefficient [-].
    tp : ndarray
        Coefficients in :data:`tireforce.simulator.tire.TIRE_KEYS` order.
    lam_ky : float
        Cornering-stiffness scaling of this axle [-].

    Returns
    -------
    fx, fy : float
        Longitudinal and lateral force in the wheel frame [N].
    """
    if fz <= 0.0:
        return 0.0, 0.0
    fz0 = tp[0]
    dfz = (fz - fz0) / fz0
    kx = fz * tp[6] * math.exp(tp[7] * dfz)
    xk = fz / (tp[14] * fz0)
    ky = lam_ky * tp[13] * fz0 * 2.0 * xk / (1.0 + xk * xk)
    rolling = max(1.0 + kappa, MIN_ROLLING)
    sx = kappa / rolling
    sy = math.tan(alpha) / rolling
    s = math.sqrt(sx * sx + sy * sy)
    ratio = tp[22]
    mu_p = mu * (tp[2] + tp[3] * dfz) * (ratio + (1.0 - ratio) * math.exp(-s / tp[23]))
    fmax = mu_p * fz
    px = kx * sx
    py = ky * sy
    psi = math.sqrt(px * px + py * py)
    if psi < 1e-9:
        return px, py  # the linear limit (zero force at zero slip)
    if psi < 3.0 * fmax:
        q = psi / (3.0 * fmax)
        f = psi * (1.0 - q + q * q / 3.0)
    else:
        f = fmax
    return f * px / psi, f * py / psi


__all__ = ["MIN_ROLLING", "brush_forces"]

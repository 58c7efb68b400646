"""Body contact: the body box corners and the rotor hubs as penalty contact points against the
terrain height field (penetration along the local terrain normal, normal force k pen - c v_n >=
0, regularized Coulomb friction). Pure: no rclpy; plain floats.
"""
import math


class BodyContact:
    """Penalty contact constants of one plant (params.contact, physics step)."""
    __slots__ = ('kb', 'cb', 'fric', 'eps_b', 'ground')

    def __init__(self, contact_params, ground):
        """contact_params: landair_model.params ContactParams; ground: forces.ground.Ground."""
        cp = contact_params
        self.kb, self.cb = cp.stiffness, cp.damping
        self.fric, self.eps_b = cp.friction_factor, cp.friction_speed
        self.ground = ground

    def clear(self, p, r, box):
        """True when the bounding box of all contact points is above every bounding plane of
        the terrain (Terrain.bounding_planes: flat plane first, then the ramp's), so nothing
        touches (flight, and upright on the wheels). p: (3,) m CoM; r: 9-tuple body -> world;
        box: ((3,) centre, (3,) half extents) m in body axes rel. CoM."""
        px, py, pz = p
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
        (bbx, bby, bbz), (bhx, bhy, bhz) = box
        planes = self.ground.planes
        # lowest box corner above the flat plane (z = top), then above the ramp's plane
        oz = pz + r20 * bbx + r21 * bby + r22 * bbz
        clear = oz - planes[0][2] > ((r20 if r20 > 0.0 else -r20) * bhx
                                     + (r21 if r21 > 0.0 else -r21) * bhy
                                     + (r22 if r22 > 0.0 else -r22) * bhz)
        if clear and len(planes) > 1:
            pa, pb, pc = planes[1]
            g0 = r20 - pa * r00 - pb * r10
            g1 = r21 - pa * r01 - pb * r11
            g2 = r22 - pa * r02 - pb * r12
            ox = px + r00 * bbx + r01 * bby + r02 * bbz
            oy = py + r10 * bbx + r11 * bby + r12 * bbz
            clear = oz - pa * ox - pb * oy - pc > (
                (g0 if g0 > 0.0 else -g0) * bhx + (g1 if g1 > 0.0 else -g1) * bhy
                + (g2 if g2 > 0.0 else -g2) * bhz)
        return clear

    def forces(self, points, p, v, r, ow, eps_gain, fw, mw):
        """Add the contact forces of the points to the world force and moment.

        points: ((x, y, z), ...) m body axes rel. CoM; p, v: (3,) CoM position m and velocity
        m/s; r: 9-tuple; ow: (3,) rad/s world angular velocity; eps_gain: s/kg, dt / m_lim
        (the friction regularization speed is max(friction_speed, mu fn eps_gain) so its viscous
        slope stays inside the explicit step's stability limit); fw, mw: (3,) N, N m so far.
        Returns (fw, mw, total contact force (3,) N, number of pressing points).
        """
        px, py, pz = p
        vx, vy, vz = v
        owx, owy, owz = ow
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
        fwx, fwy, fwz = fw
        mwx, mwy, mwz = mw
        ground = self.ground
        planes = ground.planes
        kb, cb, fric, eps_b = self.kb, self.cb, self.fric, self.eps_b
        bcx = bcy = bcz = 0.0
        n_body = 0
        for cbx, cby, cbz in points:
            rx = r00 * cbx + r01 * cby + r02 * cbz
            ry = r10 * cbx + r11 * cby + r12 * cbz
            rz = r20 * cbx + r21 * cby + r22 * cbz
            qx, qy, qz = px + rx, py + ry, pz + rz
            for pa, pb, pc in planes:
                if qz - pa * qx - pb * qy - pc <= 0.0:
                    break
            else:
                continue                  # above every bounding plane
            h, inv, nx, ny, nz, mu = ground.below(qx, qy)
            pen = (h - qz) * inv
            if pen <= 0.0:
                continue
            vpx = vx + owy * rz - owz * ry
            vpy = vy + owz * rx - owx * rz
            vpz = vz + owx * ry - owy * rx
            vn = vpx * nx + vpy * ny + vpz * nz
            fn = kb * pen - cb * vn
            if fn <= 0.0:
                continue
            # regularized Coulomb friction against the sliding velocity
            vtx, vty, vtz = vpx - vn * nx, vpy - vn * ny, vpz - vn * nz
            mub = mu * fric
            eps = mub * fn * eps_gain
            if eps < eps_b:
                eps = eps_b
            ff = mub * fn / math.sqrt(vtx * vtx + vty * vty + vtz * vtz + eps * eps)
            fcx = fn * nx - ff * vtx
            fcy = fn * ny - ff * vty
            fcz = fn * nz - ff * vtz
            fwx += fcx
            fwy += fcy
            fwz += fcz
            mwx += ry * fcz - rz * fcy
            mwy += rz * fcx - rx * fcz
            mwz += rx * fcy - ry * fcx
            bcx += fcx
            bcy += fcy
            bcz += fcz
            n_body += 1
        return (fwx, fwy, fwz), (mwx, mwy, mwz), (bcx, bcy, bcz), n_body

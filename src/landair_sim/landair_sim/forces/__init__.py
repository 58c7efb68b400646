"""The plant's force modules (SPEC section 2), called by landair_sim.plant every physics step.
Pure: no rclpy; plain floats (they run in the plant's inner loop).

- ground: the terrain as the force modules read it (planar pieces inline, else Terrain.surface)
- rotors: motor lag and torque limit, thrust with ground effect (landair_model.aero), reaction
  and gyroscopic torques
- chassis: steering, drive torque, wheel spin (rolling resistance, brakes)
- suspension: the quarter car per corner: strut, tire normal force, tire forces
  (landair_model.tires), carcass deflections
- contact: body box corners and rotor hubs as penalty contact points
- arms: fold and tilt servos, lock pins, thrust and weight moments on the arm joints
- rigid_body: rotation matrix, the coupled body + stroke accelerations, attitude update

Conventions: world ENU, body FLU, SI units. A rotation matrix is passed as the 9-tuple r =
(r00, r01, r02, r10, r11, r12, r20, r21, r22) of body -> world (rows). Force and moment
accumulators are passed in and returned: the order of the float sums is part of the plant's
bit-exact contract (results must not change when code moves between modules).
"""
from landair_sim.forces import arms, chassis, contact, ground, rigid_body, rotors, suspension

__all__ = ['arms', 'chassis', 'contact', 'ground', 'rigid_body', 'rotors', 'suspension']

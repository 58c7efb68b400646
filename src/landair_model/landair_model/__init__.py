"""The landair robot model, shared by the simulator (landair_sim) and the controllers
(landair_control, landair_fsm). Pure Python: never imports rclpy or the simulator.

- ``params``: PlantParams (every physical parameter, SI units, validated) and load_plant_params.
- ``geometry``: arm kinematics, rotor positions, inertia, contact and ride heights.
- ``aero``: the rotor ground-effect law; ``tires``: the magic-formula tire law.
- ``terrain``: the height field (flat area, slope, ISO 8608 roughness, friction).
- ``commands``: ActuatorInput, ServoInput, Disturbance (the command data types).
- ``modes``: the FSM's Mode enum (the values of landair_msgs/Mode.msg) and arm configurations.
"""
